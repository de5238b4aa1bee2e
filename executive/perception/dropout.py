"""The ``perception-dropout`` fault: a frame that misses one object, as a camera does when a top is
occluded or washed out. Wraps any perception, so the tree's handling is the same for every source."""

from __future__ import annotations

from collections.abc import Callable

from executive.faults import FaultInjector
from executive.perception.protocol import ObjectPerception
from executive.world import ObjectState


class DropoutPerception:
    """Drops one object (chosen by the injector's generator) from a frame when the fault fires."""

    def __init__(self, inner: ObjectPerception, faults: FaultInjector, now_s: Callable[[], float]) -> None:
        self.inner = inner
        self.name = inner.name
        self._faults = faults
        self._now_s = now_s

    def perceive(self) -> tuple[ObjectState, ...]:
        objects = self.inner.perceive()
        if not objects or not self._faults.fires("perception-dropout"):
            return objects
        dropped = objects[int(self._faults.rng.integers(len(objects)))]
        detail = f"object {dropped.object_id} left out of a frame"
        self._faults.record(self._now_s(), "perception-dropout", detail)
        return tuple(o for o in objects if o.object_id != dropped.object_id)

    def warnings(self) -> tuple[str, ...]:
        return self.inner.warnings()

    def close(self) -> None:
        self.inner.close()
