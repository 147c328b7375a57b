"""What the closed loop's nodes check at their edge: stamps, /clock, their own outputs, status.

The value bounds live in the core (`rw_ros.model.spacecraft`, doc/interface.md "Bounds"); here
are the rules every node applies the same way around them, on the `RefusalCounter` the runtime
already gives each node (one count, one summary line a second, `refused_inputs`):

- a stamp ahead of the node's own clock by more than a tolerance, or before what the node has
  already applied, is refused (`stamp_refusal`), never adopted as the new time;
- a `/clock` that is not a valid time is refused before rclpy's time source sees it
  (`guard_time_source`): counted as a refused clock, not as a failed callback;
- a node that refused something in the last second is never OK: WARN with the counts, ERROR
  when what failed is the node's own job (a callback that raised, an output not finite)
  (`apply_refusal_status`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from rw_ros.nodes.runtime import RefusalCounter, clock_refusal

__all__ = ['FAILURE_KINDS', 'STAMP_AHEAD_TOLERANCE_NS', 'apply_refusal_status', 'finite',
           'guard_time_source', 'stamp_refusal', 'take_over_time_source']

STAMP_AHEAD_TOLERANCE_NS = 500_000_000
"""How far (ns) a message may be stamped ahead of the receiving node's clock: stamps of one
host's nodes agree to far better; a message further ahead is refused (doc/interface.md)."""

FAILURE_KINDS = frozenset({'callback', 'output'})
"""Refusal kinds that mean the node could not do its job (ERROR), not that it refused input."""

STATUS_WINDOW_S = 1.0
"""A node WARNs (or ERRORs) while it refused something within this much steady time."""


def stamp_refusal(stamp_ns: int, now_ns: int, last_ns: int | None = None,
                  tolerance_ns: int = STAMP_AHEAD_TOLERANCE_NS) -> str | None:
    """Why a message stamped `stamp_ns` is refused by a node whose clock reads `now_ns` and which
    has applied up to `last_ns` (all ns), or None to take it."""
    if stamp_ns > now_ns + tolerance_ns:
        return (f'stamped {stamp_ns} ns, {(stamp_ns - now_ns) * 1e-9:.9g} s ahead of the node '
                f'clock ({now_ns} ns; at most {tolerance_ns * 1e-9:g} s allowed)')
    if last_ns is not None and stamp_ns < last_ns:
        return f'stamped {stamp_ns} ns, before {last_ns} ns already applied'
    return None


def finite(values: Iterable[float]) -> bool:
    """Whether every value is finite (an overflowing sum of finite values counts as finite)."""
    return all(math.isfinite(float(v)) for v in values)


def guard_time_source(node: Any, refusals: RefusalCounter, count: bool = True) -> bool:
    """Put the runtime's /clock rule in front of rclpy's time source of `node`.

    rclpy's `TimeSource.clock_callback` raises on a negative time, which the spin loop would
    count as a failed callback. The guard refuses such a clock first (kind 'clock'; `count`
    False where the node's own `SimClock` already counts it). Wraps the subscription the time
    source has, and the callback it subscribes with later (use_sim_time set at run time).
    False if this rclpy has no such time source (nothing changed).
    """
    source = getattr(node, '_time_source', None)
    original = getattr(source, 'clock_callback', None)
    if source is None or original is None:
        return False

    def guarded(msg: Any) -> None:
        reason = clock_refusal(msg)
        if reason is not None:
            if count:
                refusals.refuse('clock', reason)
            return
        original(msg)

    source.clock_callback = guarded
    sub = getattr(source, '_clock_sub', None)
    if sub is not None:
        sub.callback = guarded
    return True


def take_over_time_source(node: Any) -> Callable[[Any], None] | None:
    """Remove the /clock subscription of rclpy's time source of `node`; return the callback
    that sets the node's clock from a /clock message, for the node's own subscription to call.

    A node with a /clock subscription of its own (wheel_node's `SimClock`) otherwise receives
    every /clock twice (100 a second per wheel in the paced loop). None, and nothing changed,
    where this rclpy's time source has no such subscription (use_sim_time off).
    """
    source = getattr(node, '_time_source', None)
    sub = getattr(source, '_clock_sub', None)
    if source is None or sub is None:
        return None
    node.destroy_subscription(sub)
    source._clock_sub = None  # noqa: SLF001 - rclpy has no public way to share its /clock
    return source.clock_callback


def apply_refusal_status(array: DiagnosticArray, refusals: RefusalCounter) -> DiagnosticArray:
    """The node's status made WARN (ERROR for FAILURE_KINDS) while it refused something in the
    last STATUS_WINDOW_S, its message naming each kind with its count so far; in place."""
    recent = refusals.recent(STATUS_WINDOW_S)
    if not recent or not array.status:
        return array
    status = array.status[0]
    level = DiagnosticStatus.ERROR if FAILURE_KINDS & recent.keys() else DiagnosticStatus.WARN
    if ord(level) > ord(status.level):
        status.level = level
    counts = ', '.join(f'{kind} {n}' for kind, n in sorted(recent.items()))
    words = ('failed' if level == DiagnosticStatus.ERROR else 'refused') + \
        f' in the last second: {counts}'
    status.message = words if status.message in ('', 'ok') else f'{status.message}; {words}'
    status.values.append(KeyValue(key='refused_recently', value=counts))
    return array
