"""What wheel_node's physics thread takes and gives: its inbox of inputs from the executor
thread, the check of each output before it is published, the loop's rate statistics, and its
first answer on sim time sent again to readers that matched late."""

from __future__ import annotations

import dataclasses
import math
import operator
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rw_ros.interface.closed_loop import WHEEL_ANSWER_TOPICS
from rw_ros.model.wheel import Output
from rw_ros.model.wheel.inputs import ClearFaultsInput, Input, ParameterInput, ResetInput


@dataclass(frozen=True)
class Arrival:
    """One core input for the physics thread, stamped on the loop's time base (ns) and epoch."""

    arrival_ns: int
    input: Input
    epoch: int = 0

    @property
    def at_boundary(self) -> bool:
        """Whether it waits for the cycle boundary (parameter changes, resets, fault clearing)."""
        return isinstance(self.input, (ParameterInput, ResetInput, ClearFaultsInput))


class Inbox:
    """Inputs from the executor thread to the physics thread, in arrival order."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._items: list[Arrival] = []

    def put(self, item: Arrival) -> None:
        """Append one input."""
        with self._lock:
            self._items.append(item)

    def take_until(self, t_ns: int, epoch: int = 0) -> list[Arrival]:
        """Remove and return the inputs that arrived at or before t_ns, or in an older epoch."""
        if not self._items:  # most cycles; a put meanwhile is taken next cycle, as after the lock
            return []
        with self._lock:
            n = 0
            while n < len(self._items) and (self._items[n].arrival_ns <= t_ns
                                            or self._items[n].epoch < epoch):
                n += 1
            taken, self._items = self._items[:n], self._items[n:]
        return taken


def non_finite_field(out: Output) -> str | None:
    """The name of the first field of an output that is not finite, or None (all published)."""
    # Fast path, every cycle: a NaN or an infinity makes the sum NaN or infinite. A sum that
    # overflows although every term is finite falls through to the field-by-field search.
    floats, vectors = _numeric_fields(out)
    total = sum(floats(out))
    for vector in vectors(out):
        total += sum(vector.tolist())
    if math.isfinite(total):
        return None
    for f in dataclasses.fields(out):
        value = getattr(out, f.name)
        if isinstance(value, float):
            if not math.isfinite(value):
                return f'{f.name} ({value!r})'
        elif isinstance(value, np.ndarray) and not np.isfinite(value).all():
            return f'{f.name} ({value.tolist()!r})'
    return None


_NUMERIC_FIELDS: dict[type, tuple[Callable[[Any], tuple], Callable[[Any], tuple]]] = {}


def _numeric_fields(out: Output) -> tuple[Callable[[Any], tuple], Callable[[Any], tuple]]:
    """Getters of an output's float fields and of its vector fields (each a tuple, also of
    one), found once per class from an instance."""
    found = _NUMERIC_FIELDS.get(type(out))
    if found is None:
        values = [(f.name, getattr(out, f.name)) for f in dataclasses.fields(out)]
        floats = [n for n, v in values if isinstance(v, float)]
        vectors = [n for n, v in values if isinstance(v, np.ndarray)]
        found = _NUMERIC_FIELDS[type(out)] = (_getter(floats), _getter(vectors))
    return found


def _getter(names: list[str]) -> Callable[[Any], tuple]:
    """A getter of these attributes as a tuple (of any number of them)."""
    if len(names) == 1:
        one = operator.attrgetter(names[0])
        return lambda obj: (one(obj),)
    return operator.attrgetter(*names) if names else lambda obj: ()


def zero_output(out: Output) -> Output:
    """The output with every float and vector zeroed (what is published for an unusable state)."""
    zeros = {f.name: (0.0 if isinstance(getattr(out, f.name), float) else np.zeros(3))
             for f in dataclasses.fields(out)
             if isinstance(getattr(out, f.name), (float, np.ndarray))}
    return dataclasses.replace(out, **zeros)


class CycleStats:
    """Achieved rate and worst period error of the telemetry loop since the last report."""

    def __init__(self, now_s: float) -> None:
        self._t_report = now_s
        self._t_last = now_s
        self._count = 0
        self._worst_s = 0.0

    def cycle(self, now_s: float, period_s: float) -> None:
        """Record one published cycle at wall time now_s."""
        self._worst_s = max(self._worst_s, abs((now_s - self._t_last) - period_s))
        self._t_last = now_s
        self._count += 1

    def report(self, now_s: float) -> tuple[float, float]:
        """(achieved rate in Hz, worst period error in ms) since the last report; restart."""
        span = now_s - self._t_report
        rate = self._count / span if span > 0.0 else 0.0
        worst = self._worst_s * 1e3
        self._t_report, self._count, self._worst_s = now_s, 0, 0.0
        return rate, worst


class FirstAnswer:
    """A wheel's first period on sim time, sent again to readers matched after it went out.

    A paced spacecraft holds its clock at the first period until every wheel's answer
    (WHEEL_ANSWER_TOPICS) is in, and it sends its first `/clock` once its own readers have
    matched. DDS announces a node's publications and its subscriptions separately, so a wheel can
    hear that `/clock` before its writers have matched the spacecraft's readers: the answer went
    out to no one (volatile) and the loop held until STARTUP_WAIT_S. While no second cycle is
    due, a topic whose matched readers grew since the answer is sent it again.
    """

    def __init__(self, pubs: dict[str, Any], first: dict[str, Any]) -> None:
        self._pubs = pubs
        self._first = {t: first[t] for t in WHEEL_ANSWER_TOPICS if t in first}
        self._readers = {t: pubs[t].get_subscription_count() for t in self._first}

    def send_to_late_readers(self) -> None:
        """Send the first answer again on each topic that matched readers since it went out."""
        for topic, msg in self._first.items():
            readers = self._pubs[topic].get_subscription_count()
            if readers > self._readers[topic]:
                self._readers[topic] = readers
                self._pubs[topic].publish(msg)
