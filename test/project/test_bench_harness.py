"""The benchmark harness's statistics and RESULTS.md rendering, on synthetic data (no timing).

`make bench` measures; these tests check that what it computes from arrival times is right:
lost and doubled cycles, late cycles, the rate error and the jitter percentiles against values
worked out by hand, and that rewriting RESULTS.md keeps every earlier run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'benchmarks'))

from _harness import PREVIOUS, Part, Row, cycle_indices, cycle_stats, percentile, render_results  # noqa: E402
from _live import collapsed  # noqa: E402

T0_STAMP = 1_700_000_000_123_456_789
"""A wall-clock start stamp, ns (as a node's clock gives)."""


def schedule(rate_hz: float, n: int, delay_ns: dict[int, float] | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Stamps as wheel_node makes them (t_start + round(k·1e9/rate)) and on-time arrivals
    0.5 ms after each, with `delay_ns` added to chosen cycles' arrivals."""
    k = np.arange(n)
    stamps = T0_STAMP + np.rint(k * 1e9 / rate_hz).astype(np.int64)
    arrivals = 5_000_000_000 + np.rint(k * 1e9 / rate_hz + 500_000).astype(np.int64)
    for i, d in (delay_ns or {}).items():
        arrivals[i] += int(d)
    return stamps, arrivals


def test_a_perfect_stream_has_nothing_missed_and_no_jitter() -> None:
    """Every cycle once, on time: nothing lost, doubled or late; rate error 0; jitter 0."""
    s = cycle_stats(*schedule(1000.0, 5000), 1000.0)
    assert (s.expected, s.received, s.lost, s.doubled, s.late) == (5000, 5000, 0, 0, 0)
    assert s.missed == 0
    assert abs(s.rate_error) < 1e-9
    assert s.jitter_max_ms < 1e-5


def test_cycle_indices_follow_rounded_stamps_at_a_rate_with_a_fractional_period() -> None:
    """300 Hz: periods of 3333333 or 3333334 ns still give consecutive indices."""
    stamps, _ = schedule(300.0, 1000)
    assert list(cycle_indices(stamps, 300.0)) == list(range(1000))


def test_lost_and_doubled_cycles_are_counted() -> None:
    """Cycles 10 and 11 never arrive, cycle 50 arrives twice: 2 lost, 1 doubled."""
    stamps, arrivals = schedule(100.0, 1000)
    keep = np.ones(1000, bool)
    keep[[10, 11]] = False
    stamps = np.concatenate([stamps[keep], stamps[[50]]])
    arrivals = np.concatenate([arrivals[keep], arrivals[[50]] + 100_000])
    s = cycle_stats(stamps, arrivals, 100.0)
    assert (s.expected, s.received, s.lost, s.doubled) == (1000, 999, 2, 1)
    assert s.missed == 2


def test_a_cycle_more_than_a_period_behind_is_late_and_sets_the_jitter() -> None:
    """Cycle 300 of 1000 Hz arrives 1.5 ms late (after cycle 301): one late cycle; the two
    intervals around it are 2.5 ms and -0.5 ms, so the worst |interval - period| is 1.5 ms;
    0.9 ms late is jitter but not late."""
    s = cycle_stats(*schedule(1000.0, 2000, {300: 1.5e6}), 1000.0)
    assert s.late == 1 and s.lost == 0 and s.doubled == 0
    assert s.jitter_max_ms == pytest.approx(1.5, abs=1e-3)
    s = cycle_stats(*schedule(1000.0, 2000, {300: 0.9e6}), 1000.0)
    assert s.late == 0
    assert s.jitter_max_ms == pytest.approx(0.9, abs=1e-3)


def test_input_order_does_not_matter() -> None:
    """The statistics of shuffled messages are those of the ordered ones."""
    stamps, arrivals = schedule(500.0, 3000, {7: 3e6, 900: 1e6})
    order = np.random.default_rng(3).permutation(stamps.size)
    assert cycle_stats(stamps[order], arrivals[order], 500.0) == cycle_stats(
        stamps, arrivals, 500.0)


def test_the_rate_error_is_the_fitted_period_against_the_nominal_one() -> None:
    """Arrivals 1e-4 slower than the stamps' rate: rate error +1e-4; the fitted schedule takes
    the drift, so it shows as the rate error, not as late cycles; nothing lost."""
    stamps, _ = schedule(1000.0, 20000)
    arrivals = np.rint(np.arange(20000) * 1e6 * (1.0 + 1e-4)).astype(np.int64)
    s = cycle_stats(stamps, arrivals, 1000.0)
    assert s.rate_error == pytest.approx(1e-4, rel=1e-6)
    assert s.lost == 0 and s.late == 0
    assert s.jitter_max_ms == pytest.approx(1e-4, rel=1e-3)  # each interval 0.1 µs long


def test_a_stall_and_its_burst_are_late_cycles_not_a_rate_error() -> None:
    """At 1 kHz the receiver stalls for 0.5 s, then cycles 1000-1499 arrive at once, 0.3 ms
    after 1500: the rate error stays 0 (the schedule is the earliest arrivals, not a fit through
    the burst); the 500 cycles, each 1.3 ms or more behind, are late; the worst interval
    error is that into cycle 1000, 501.3 - 1 ms."""
    stamps, arrivals = schedule(1000.0, 20000)
    arrivals[1000:1500] = arrivals[1500] + 300_000
    s = cycle_stats(stamps, arrivals, 1000.0)
    assert abs(s.rate_error) < 1e-9
    assert s.late == 500 and s.lost == 0
    assert s.jitter_max_ms == pytest.approx(500.3, abs=1e-6)
    # A stall longer than a twentieth of the window (a whole piece of the envelope) as well.
    arrivals[4000:6000] += np.arange(2000)[::-1] * 1_000_000
    s = cycle_stats(stamps, arrivals, 1000.0)
    assert abs(s.rate_error) < 1e-9
    assert s.late == 500 + 1998  # 4000 + i is 1999 - i ms behind: late for i < 1998


def test_jitter_percentiles_of_known_interval_errors() -> None:
    """Interval errors 0, 1, ..., 999 µs in a shuffled order: p50 499.5 µs, p99 989.01 µs
    (linear interpolation), max 999 µs."""
    errors_ns = np.random.default_rng(1).permutation(np.arange(1000) * 1000)
    period_ns = 10_000_000
    arrivals = np.concatenate([[0], np.cumsum(period_ns + errors_ns)])
    stamps = T0_STAMP + np.arange(1001) * period_ns
    s = cycle_stats(stamps, arrivals, 100.0)
    assert s.jitter_p50_ms == pytest.approx(0.4995, abs=1e-9)
    assert s.jitter_p99_ms == pytest.approx(0.98901, abs=1e-9)
    assert s.jitter_max_ms == pytest.approx(0.999, abs=1e-9)
    assert percentile([], 50) != percentile([], 50)  # NaN when there is nothing


def test_too_few_messages_are_refused() -> None:
    """One message gives no rate or interval: a clear error, not a number."""
    with pytest.raises(ValueError, match='too few'):
        cycle_stats([T0_STAMP], [0], 100.0)


def _run(title: str, figure: str) -> tuple[str, list[Part]]:
    part = Part('1. Telemetry', 'what it measures', [
        Row('100 Hz', target='0', figure=figure, baseline='0', ratio='–', verdict='met'),
        Row('broken', verdict='failed: no messages within 90 s')])
    return title, [part]


def test_rewriting_results_keeps_every_earlier_run_once() -> None:
    """A hand-written file, then two runs: the newest run first, then the runs before it and the
    hand-written tables, one 'Previous runs' heading, the intro once."""
    hand = '# Benchmark results\n\nHand-written intro.\n\n## Physics core\n\n| a |\n|---|\n'
    intro = 'Written by make bench.'
    machine = ['cores: 2']
    title, parts = _run('Run of day 1', 'fig-1')
    first = render_results(title, intro, machine, parts, hand)
    title, parts = _run('Run of day 2', 'fig-2')
    second = render_results(title, intro, machine, parts, first)
    assert second.startswith('# Benchmark results\n\nWritten by make bench.')
    assert second.count(intro) == 1
    assert second.count(PREVIOUS) == 1
    for text in ('Run of day 2', 'Run of day 1', 'Hand-written intro.', '## Physics core',
                 'fig-2', 'fig-1'):
        assert text in second, text
    assert (second.index('Run of day 2') < second.index(PREVIOUS) < second.index('Run of day 1')
            < second.index('## Physics core'))
    assert second.index('fig-2') < second.index(PREVIOUS) < second.index('fig-1')
    assert '| broken | – | – | – | – | failed: no messages within 90 s |  |' in second
    assert render_results(title, intro, machine, parts, '').count(PREVIOUS) == 0


def test_profile_summary_of_collapsed_stacks() -> None:
    """py-spy's raw format: inclusive counts once per stack, self at the leaf, waits left out."""
    text = ('main (a.py:1);loop (a.py:5);publish (b.py:9) 6\n'
            'main (a.py:1);loop (a.py:5);advance (c.py:2) 3\n'
            'main (a.py:1);loop (a.py:7);loop (a.py:8) 1\n'
            'main (a.py:1);Condition.wait (threading.py:300) 90\n')
    incl, self_, total = collapsed(text)
    assert total == 10
    assert incl['loop (a.py)'] == 10 and incl['publish (b.py)'] == 6
    assert self_['publish (b.py)'] == 6 and self_['loop (a.py)'] == 1
    assert 'Condition.wait (threading.py)' not in incl
