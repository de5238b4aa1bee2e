"""Fault injection: the things that go wrong on a real cell, injected on purpose and seeded by the run.

``executive run --fault KIND:PROBABILITY`` (repeatable) or the config's ``faults`` list chooses them.
Each kind has one *opportunity* where it may fire, drawn once per opportunity with its probability:

=====================  ==========================================================================
kind                   opportunity (where it fires)
=====================  ==========================================================================
grasp-slip             each grasp that caught an object: it slips out of the fingers on the lift
push-nudge             each push line that ends: one object is nudged 5-8 cm off the prediction
perception-dropout     each perception: one object is missing from the frame
ik-failure             each IK solve for a chosen action's keyframe: no solution
protective-stop        each trajectory: the controller stops the arm part-way (operator unlocks)
connection-loss        each trajectory: the link to the controller drops part-way, comes back later
edge-knock             each return home: one object is knocked to a few cm from a table edge
=====================  ==========================================================================

The injector draws from its own generator, a child of the run's seed (spawn key 3), and draws only
for kinds that are configured, so a fault-free run and the scenes of every run are unchanged.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Literal, Protocol, get_args, runtime_checkable

import numpy as np

FaultKind = Literal[
    "grasp-slip",
    "push-nudge",
    "perception-dropout",
    "ik-failure",
    "protective-stop",
    "connection-loss",
    "edge-knock",
]
FAULT_KINDS: tuple[str, ...] = get_args(FaultKind)
FAULT_SPAWN_KEY = 3  # children of the seed: 0 scene, 1 planning, 2 sensors, 3 faults


class FaultSpecError(ValueError):
    """A ``KIND:PROBABILITY`` text that does not name a fault kind and a probability in [0, 1]."""


class _KindAndProbability(Protocol):
    @property
    def kind(self) -> str: ...

    @property
    def probability(self) -> float: ...


@runtime_checkable
class _WithLimit(Protocol):
    @property
    def limit(self) -> int | None: ...


@dataclass(frozen=True)
class FaultSpec:
    kind: FaultKind
    probability: float


def parse_fault(text: str) -> FaultSpec:
    """``"grasp-slip:0.2"`` -> FaultSpec; the error message says which part is wrong."""
    kind, sep, prob_text = text.partition(":")
    if not sep:
        raise FaultSpecError(f"{text!r}: expected KIND:PROBABILITY, e.g. grasp-slip:0.2")
    if kind not in FAULT_KINDS:
        raise FaultSpecError(f"{text!r}: unknown fault kind {kind!r} (known: {', '.join(FAULT_KINDS)})")
    try:
        probability = float(prob_text)
    except ValueError:
        raise FaultSpecError(f"{text!r}: probability {prob_text!r} is not a number") from None
    if not 0.0 <= probability <= 1.0:
        raise FaultSpecError(f"{text!r}: probability must be in [0, 1], got {probability}")
    return FaultSpec(kind, probability)  # type: ignore[arg-type]


def fault_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(FAULT_SPAWN_KEY,)))


@dataclass(frozen=True)
class InjectedFault:
    t_s: float
    kind: str
    detail: str

    def jsonable(self) -> dict[str, object]:
        return {"t_s": round(self.t_s, 3), "kind": self.kind, "detail": self.detail}


@dataclass
class FaultInjector:
    """Decides, per opportunity, whether a configured fault fires; keeps the record of what fired.

    One injector per episode, shared by the driver, the perception and the motion generator, so the
    draws happen in the one order the episode's events happen in (deterministic for a seed).
    """

    probabilities: dict[str, float]
    rng: np.random.Generator
    limits: dict[str, int] = field(default_factory=dict)  # at most this many fire, per kind
    injected: list[InjectedFault] = field(default_factory=list)
    _fired: dict[str, int] = field(default_factory=dict)

    @classmethod
    def from_specs(cls, specs: Iterable[_KindAndProbability], seed: int) -> FaultInjector:
        probabilities: dict[str, float] = {}
        limits: dict[str, int] = {}
        for spec in specs:  # a kind given twice: the last one wins, like a repeated CLI flag
            probabilities[spec.kind] = spec.probability
            limit = spec.limit if isinstance(spec, _WithLimit) else None
            limits.pop(spec.kind, None)
            if limit is not None:
                limits[spec.kind] = limit
        return cls(probabilities, fault_rng(seed), limits)

    @classmethod
    def none(cls) -> FaultInjector:
        return cls({}, np.random.default_rng(0))

    def configured(self, kind: str) -> bool:
        return self.probabilities.get(kind, 0.0) > 0.0

    def fires(self, kind: str) -> bool:
        """One opportunity for ``kind``: draws only if the kind is configured (so others are unaffected)."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind {kind!r}")
        probability = self.probabilities.get(kind, 0.0)
        if probability <= 0.0 or self._fired.get(kind, 0) >= self.limits.get(kind, 1 << 62):
            return False
        if not self.rng.random() < probability:
            return False
        self._fired[kind] = self._fired.get(kind, 0) + 1
        return True

    def record(self, t_s: float, kind: str, detail: str) -> None:
        """Called by whoever injected the fault, once it has really been applied."""
        self.injected.append(InjectedFault(t_s, kind, detail))

    def jsonable(self) -> list[dict[str, object]]:
        return [f.jsonable() for f in self.injected]
