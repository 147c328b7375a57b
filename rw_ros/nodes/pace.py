"""The paced clock's honesty: the pace it achieves, who holds it back, and when it stands still.

spacecraft_node's `_Pacer` publishes `/clock` one period at a time once every wheel and the
controller answered; a wheel or controller that is alive but slow is waited for (issue 18). This
module keeps the account of that waiting, so the node can say so: `PaceWatch.note(waiting_for)`
at every look of the pacer (what it waits for now: wheel namespaces, 'controller', the wheel
topics' publishers at the start, or 'clock.speed' when the pace is the one asked for), and
`stepped(clock_ns)` at every period published. `report` (every PACE_REPORT_S of wall time) gives
a WARN line when the pace is below PACE_LOW of clock.speed, naming who held it back longest;
`stall` gives the status's words once no period has been published for STALL_S.

Standard library only, wall time (time.monotonic) passed in, so that it is tested on its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

PACE_REPORT_S = 2.0
"""Wall time over which the achieved pace is measured and reported, s."""
PACE_LOW = 0.9
"""A pace below this fraction of clock.speed is reported (WARN)."""
STALL_S = 3.0
"""Wall time without a published period after which the status says what the loop waits for."""
BY_DESIGN = 'clock.speed'
"""What the pacer "waits for" while it keeps the pace asked for: not a limit, never blamed."""


@dataclass
class PaceWatch:
    """The pace of a paced clock over wall time and who held it back (see the module)."""

    now_s: float
    """Wall time (monotonic s) at the start."""
    clock_ns: int = 0
    _last_note_s: float = field(init=False)
    _waiting: tuple[str, ...] = field(init=False, default=())
    _waited_s: dict[str, float] = field(init=False, default_factory=dict)
    _window_start: tuple[float, int] = field(init=False)
    _last_step_s: float = field(init=False)

    def __post_init__(self) -> None:
        self._last_note_s = self.now_s
        self._window_start = (self.now_s, self.clock_ns)
        self._last_step_s = self.now_s

    def note(self, waiting_for: tuple[str, ...], now_s: float) -> None:
        """What the pacer waits for from now on (empty: nothing); the time since the last note
        is charged to what it waited for until now."""
        dt = now_s - self._last_note_s
        if dt > 0.0:
            for who in self._waiting:
                self._waited_s[who] = self._waited_s.get(who, 0.0) + dt
        self._last_note_s = now_s
        self._waiting = tuple(waiting_for)

    def stepped(self, clock_ns: int, now_s: float) -> None:
        """A period was published at clock_ns (ns)."""
        self.clock_ns = clock_ns
        self._last_step_s = now_s

    def waiting_for(self) -> tuple[str, ...]:
        """What the pacer waits for now."""
        return self._waiting

    def stall(self, now_s: float) -> str | None:
        """The status's words when no period has been published for STALL_S, else None."""
        idle = now_s - self._last_step_s
        if idle < STALL_S:
            return None
        what = ', '.join(self._waiting) or 'nothing it can name'
        return f'no progress for {idle:.0f} s of wall time: waiting for {what}'

    def report(self, speed: float, now_s: float) -> str | None:
        """Close the current window: a WARN line if the pace fell below PACE_LOW × speed
        (speed in model s per wall s; 0.0 asks for no pace), else None."""
        self.note(self._waiting, now_s)
        start_s, start_ns = self._window_start
        span = now_s - start_s
        waited, self._waited_s = self._waited_s, {}
        self._window_start = (now_s, self.clock_ns)
        if span <= 0.0 or speed <= 0.0:
            return None
        pace = (self.clock_ns - start_ns) * 1e-9 / span
        if pace >= PACE_LOW * speed:
            return None
        blamed = sorted(((s, who) for who, s in waited.items() if who != BY_DESIGN),
                        reverse=True)
        if not blamed:  # held by clock.speed alone (changed in the window): the pace asked for
            return None
        limits = ', '.join(f'{who} ({s / span:.0%} of the time)' for s, who in blamed[:3])
        return (f'paced clock at {pace:.3g} model s per wall s over the last {span:.1f} s, '
                f'below clock.speed {speed:g}: waiting for {limits}; the loop is slowed, no '
                'period is lost')
