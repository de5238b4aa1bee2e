"""Behaviour trees from YAML: a registry of behaviour types with typed params, and a strict loader.

A tree file names behaviours from the registry, so the tree's shape can change without code and is
validated before anything runs. Every error is one line naming the file, the node path
(``root.children[1].child``) and the reason. Building does no I/O: a loaded tree can be rendered, or
bound to a robot with :func:`setup_tree`.

Format::

    name: push-pick                      # optional, with an optional description
    root:
      type: Fallback                     # composites: Sequence, Fallback (alias Selector)
      name: Sort                         # optional everywhere; defaults to the type's own name
      memory: false                      # composites only, default true (see DEFAULT_MEMORY)
      children: [...]                    # at least one
    # decorators (SuccessIsRunning, Inverter, FailureIsSuccess, Retry) take `child:` and `params:`
    # a leaf is a bare type name ("Perceive") or {type: Plan, name: ..., params: {planner: greedy}}
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import py_trees
import yaml
from py_trees.behaviour import Behaviour

from executive.behaviours import (
    PLANNER_NAMES,
    AllSorted,
    Approach,
    Home,
    IsAction,
    LiftClear,
    MarkActionFailed,
    Perceive,
    PickAndPlace,
    Plan,
    Push,
    Retract,
    StepBudgetLeft,
)

if TYPE_CHECKING:
    from executive.context import ExecutiveContext

# Memory on by default: a sequence without memory restarts from its first child every tick, which would
# re-plan or re-start a finished motion while a later sibling runs. Reactive guards must opt out.
DEFAULT_MEMORY = True


class TreeFileError(ValueError):
    """A tree file (or dict) that cannot be built; the one-line message says where and why."""


@dataclass(frozen=True)
class Param:
    kind: type[bool] | type[int] | type[float] | type[str]
    required: bool = False
    choices: tuple[str, ...] = ()
    positive: bool = False
    help: str = ""

    def check(self, value: object) -> str | None:
        """Why ``value`` is not acceptable, or None."""
        if isinstance(value, bool) and self.kind is not bool:
            return f"expected {self.kind.__name__}, got bool"
        ok = isinstance(value, int | float) if self.kind is float else isinstance(value, self.kind)
        if not ok:
            return f"expected {self.kind.__name__}, got {type(value).__name__}"
        if self.choices and value not in self.choices:
            return f"{value!r} is not one of {', '.join(self.choices)}"
        if self.positive and isinstance(value, int | float) and value <= 0:
            return f"must be > 0, got {value}"
        return None


@dataclass(frozen=True)
class BehaviourType:
    factory: Callable[..., Behaviour]
    summary: str
    params: Mapping[str, Param] = field(default_factory=dict)


_TIMEOUT = {"timeout_factor": Param(float, positive=True, help="step timeout = duration * factor + margin")}

BEHAVIOURS: dict[str, BehaviourType] = {
    "Perceive": BehaviourType(Perceive, "perceive the table into /perception/objects and /perception/world"),
    "AllSorted": BehaviourType(AllSorted, "SUCCESS iff every perceived object is in its goal region"),
    "StepBudgetLeft": BehaviourType(
        StepBudgetLeft,
        "SUCCESS while fewer than max_actions actions were planned",
        {"max_actions": Param(int, positive=True, help="default: config max_actions")},
    ),
    "Plan": BehaviourType(
        Plan, "plan the next action into /planning/plan", {"planner": Param(str, choices=PLANNER_NAMES)}
    ),
    "IsAction": BehaviourType(
        IsAction, "SUCCESS iff the plan's action is of this kind",
        {"kind": Param(str, required=True, choices=("push", "pick"))},
    ),
    "Approach": BehaviourType(Approach, "move above the push start, then down to it", _TIMEOUT),
    "Push": BehaviourType(Push, "constant-speed line to the push end", _TIMEOUT),
    "Retract": BehaviourType(Retract, "straight up after the push", _TIMEOUT),
    "PickAndPlace": BehaviourType(PickAndPlace, "overhead pick, carry, place, release", _TIMEOUT),
    "Home": BehaviourType(Home, "joint move to the home posture", _TIMEOUT),
    "LiftClear": BehaviourType(LiftClear, "recovery: lift straight up unless already clear", _TIMEOUT),
    "MarkActionFailed": BehaviourType(
        MarkActionFailed, "recovery: exclude the failed action from planning until an action succeeds"
    ),
}

COMPOSITES: dict[str, type[py_trees.composites.Sequence] | type[py_trees.composites.Selector]] = {
    "Sequence": py_trees.composites.Sequence,
    "Fallback": py_trees.composites.Selector,
    "Selector": py_trees.composites.Selector,
}

DECORATORS: dict[str, tuple[Callable[..., Behaviour], Mapping[str, Param]]] = {
    "SuccessIsRunning": (py_trees.decorators.SuccessIsRunning, {}),
    "Inverter": (py_trees.decorators.Inverter, {}),
    "FailureIsSuccess": (py_trees.decorators.FailureIsSuccess, {}),
    "Retry": (py_trees.decorators.Retry, {"num_failures": Param(int, required=True, positive=True)}),
}


def known_types() -> list[str]:
    return sorted([*BEHAVIOURS, *COMPOSITES, *DECORATORS])


class _Builder:
    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, path: str, reason: str) -> TreeFileError:
        return TreeFileError(f"{self.source}: {path}: {reason}")

    def build(self, node: object, path: str) -> Behaviour:
        if isinstance(node, str):
            node = {"type": node}
        if not isinstance(node, dict):
            raise self.error(path, f"a node must be a type name or a mapping, got {type(node).__name__}")
        type_name = node.get("type")
        if not isinstance(type_name, str):
            raise self.error(path, "missing 'type'")
        name = node.get("name")
        if name is not None and (not isinstance(name, str) or not name):
            raise self.error(path, "'name' must be a non-empty string")
        if type_name in COMPOSITES:
            return self._composite(node, type_name, name, path)
        if type_name in DECORATORS:
            return self._decorator(node, type_name, name, path)
        if type_name in BEHAVIOURS:
            self._check_keys(node, {"type", "name", "params"}, path)
            spec = BEHAVIOURS[type_name]
            params = self._params(node.get("params"), spec.params, path)
            try:
                return spec.factory(name=name, **params)
            except ValueError as err:
                raise self.error(path, str(err)) from None
        raise self.error(path, f"unknown type {type_name!r}; known: {', '.join(known_types())}")

    def _check_keys(self, node: dict[str, Any], allowed: set[str], path: str) -> None:
        unknown = sorted(set(node) - allowed)
        if unknown:
            raise self.error(
                path, f"unknown key {unknown[0]!r} for {node['type']} (allowed: {', '.join(sorted(allowed))})"
            )

    def _params(self, raw: object, declared: Mapping[str, Param], path: str) -> dict[str, Any]:
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise self.error(f"{path}.params", f"must be a mapping, got {type(raw).__name__}")
        params: dict[str, Any] = {}
        for key, value in raw.items():
            if key not in declared:
                known = ", ".join(sorted(declared)) or "none"
                raise self.error(f"{path}.params", f"unknown param {key!r} (known: {known})")
            problem = declared[key].check(value)
            if problem is not None:
                raise self.error(f"{path}.params.{key}", problem)
            params[key] = float(value) if declared[key].kind is float else value
        for key, spec in declared.items():
            if spec.required and key not in params:
                raise self.error(f"{path}.params", f"missing required param {key!r}")
        return params

    def _composite(self, node: dict[str, Any], type_name: str, name: str | None, path: str) -> Behaviour:
        self._check_keys(node, {"type", "name", "memory", "children"}, path)
        memory = node.get("memory", DEFAULT_MEMORY)
        if not isinstance(memory, bool):
            raise self.error(f"{path}.memory", f"expected true or false, got {memory!r}")
        children = node.get("children")
        if not isinstance(children, list) or not children:
            raise self.error(f"{path}.children", f"{type_name} needs a non-empty list of children")
        built = [self.build(child, f"{path}.children[{i}]") for i, child in enumerate(children)]
        return COMPOSITES[type_name](name=name or type_name, memory=memory, children=built)

    def _decorator(self, node: dict[str, Any], type_name: str, name: str | None, path: str) -> Behaviour:
        self._check_keys(node, {"type", "name", "params", "child"}, path)
        factory, declared = DECORATORS[type_name]
        params = self._params(node.get("params"), declared, path)
        if "child" not in node:
            raise self.error(path, f"{type_name} needs a 'child'")
        child = self.build(node["child"], f"{path}.child")
        return factory(name=name or type_name, child=child, **params)


def tree_from_dict(data: object, source: str = "<dict>") -> Behaviour:
    """The root of the tree described by ``data`` (the parsed YAML)."""
    builder = _Builder(source)
    if not isinstance(data, dict):
        raise TreeFileError(f"{source}: the top level must be a mapping with a 'root'")
    unknown = sorted(set(data) - {"name", "description", "root"})
    if unknown:
        raise TreeFileError(
            f"{source}: unknown top-level key {unknown[0]!r} (allowed: description, name, root)"
        )
    if "root" not in data:
        raise TreeFileError(f"{source}: missing 'root'")
    return builder.build(data["root"], "root")


def load_tree(path: str | Path) -> Behaviour:
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise TreeFileError(f"{p}: no such tree file") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or err.__class__.__name__
        raise TreeFileError(f"{p}: not valid YAML{where}: {problem}") from None
    return tree_from_dict(data, source=str(p))


def setup_tree(root: Behaviour, context: ExecutiveContext) -> None:
    """Bind every node of the tree to ``context`` (``root.setup()`` alone would bind only the root)."""
    py_trees.trees.setup(root, context=context)


def render_text(root: Behaviour, show_status: bool = False) -> str:
    return py_trees.display.unicode_tree(root, show_status=show_status)
