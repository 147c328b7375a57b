"""Shared machinery of the live benchmarks: processes, CPU and RSS, arrival statistics, RESULTS.md.

- `Proc`: a command in its own process, output to a file; every `Proc` still running is stopped
  (SIGINT, then SIGKILL after a bounded wait) by `stop_all`, which the benchmarks call in a
  `finally` and at exit, so no node outlives a failed run.
- `Meter`: CPU share (user + system ticks of /proc/PID/stat over wall time) and RSS
  (/proc/PID/status) of a process, or of a process and all its descendants.
- `cycle_stats`: from (header stamp, arrival time) pairs of one topic, the cycles received against
  expected, lost, doubled and late ones, the long-run rate error and the arrival jitter.
- `render_results`: the RESULTS.md text of one run with the earlier runs kept below.

Pure parts (statistics, rendering) import numpy and scipy only: test/project/test_bench_harness.py
checks them on synthetic data. The benchmarks' own processes are in `_procs.py`.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import platform
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.stats import theilslopes

REPO = Path(__file__).resolve().parent.parent
PROCS = Path(__file__).resolve().parent / '_procs.py'
TICK_S = 1.0 / os.sysconf('SC_CLK_TCK')
PREVIOUS = '## Previous runs'
"""The heading above which RESULTS.md holds the newest run and below which every earlier one."""


# ---------------------------------------------------------------- statistics (pure)

@dataclass(frozen=True)
class CycleStats:
    """What a subscriber saw of one periodic topic over a window."""

    expected: int            # cycles from the first to the last one received
    received: int            # messages received (doubles included)
    lost: int                # cycles in the span never received
    doubled: int             # extra copies of a cycle
    late: int                # cycles arriving more than a period behind the schedule
    rate_error: float        # fitted arrival period / nominal period - 1 (signed)
    jitter_p50_ms: float     # |arrival interval - period| of consecutive cycles
    jitter_p99_ms: float
    jitter_max_ms: float

    @property
    def missed(self) -> int:
        """Cycles never received (the issue's missed cycles); lateness is `late`, apart."""
        return self.lost


def percentile(values: Sequence[float] | np.ndarray, q: float) -> float:
    """The q-th percentile (0-100, linear interpolation) of `values`; NaN when empty."""
    arr = np.asarray(values, dtype=float)
    return float(np.percentile(arr, q)) if arr.size else float('nan')


def cycle_indices(stamps_ns: np.ndarray, rate_hz: float) -> np.ndarray:
    """Cycle index of each header stamp (ns), counted from the earliest stamp."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    return np.rint((stamps - stamps.min()) * (rate_hz / 1e9)).astype(np.int64)


def cycle_stats(stamps_ns: Sequence[int] | np.ndarray, arrivals_ns: Sequence[int] | np.ndarray,
                rate_hz: float) -> CycleStats:
    """Statistics of one topic from its header stamps and arrival times (both ns) at `rate_hz`.

    The schedule is the lower envelope of the arrivals (`envelope`): a stall of the publisher,
    the transport or the subscriber delays arrivals but never brings one early, so the earliest
    arrivals show the publisher's own pace. The rate error is that line's period against the
    nominal one; a cycle is late when it arrives more than one period behind the line.
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    arrivals = np.asarray(arrivals_ns, dtype=np.int64)
    if stamps.size < 2:
        raise ValueError(f'{stamps.size} messages: too few for statistics')
    period_ns = 1e9 / rate_hz
    order = np.argsort(arrivals, kind='stable')
    idx, arr = cycle_indices(stamps, rate_hz)[order], arrivals[order]
    unique, first = np.unique(idx, return_index=True)
    expected = int(unique[-1] - unique[0] + 1)
    # The first arrival of each cycle, in cycle order: the rate, the schedule, the intervals.
    k, t = unique.astype(float), (arr[first] - arr[first].min()).astype(float)
    slope = envelope(k, t, period_ns)
    behind = t - slope * k
    late = int(np.count_nonzero(behind - behind.min() > period_ns))
    step = np.diff(unique) == 1
    jitter_ms = np.abs(np.diff(t)[step] - period_ns) / 1e6
    return CycleStats(expected=expected, received=int(idx.size),
                      lost=expected - int(unique.size), doubled=int(idx.size - unique.size),
                      late=late, rate_error=float(slope / period_ns - 1.0),
                      jitter_p50_ms=percentile(jitter_ms, 50),
                      jitter_p99_ms=percentile(jitter_ms, 99),
                      jitter_max_ms=float(jitter_ms.max()) if jitter_ms.size else float('nan'))


def envelope(k: np.ndarray, t: np.ndarray, period_ns: float, pieces: int = 20) -> float:
    """The period (ns per cycle) of the arrivals' lower envelope: the Theil-Sen slope through
    the earliest arrival, relative to the nominal period, of each of `pieces` equal runs of
    cycles (fewer when there are few). The median of the pairwise slopes ignores the pieces
    that a stall covers whole."""
    pieces = max(1, min(pieces, k.size // 2))
    ks, ts = [], []
    for chunk in np.array_split(np.arange(k.size), pieces):
        j = chunk[np.argmin(t[chunk] - k[chunk] * period_ns)]
        ks.append(k[j])
        ts.append(t[j])
    if pieces == 1:
        return period_ns
    return float(theilslopes(ts, ks)[0])


# ---------------------------------------------------------------- RESULTS.md (pure)

@dataclass(frozen=True)
class Row:
    """One line of a part's table: a measure with its target, figure, baseline and ratio."""

    measure: str
    target: str = '–'
    figure: str = '–'
    baseline: str = '–'
    ratio: str = '–'
    verdict: str = '–'       # 'met', 'missed', '–' (no target) or 'failed: <why>'
    note: str = ''


@dataclass
class Part:
    """One part of the run: a title, what it measures, and its rows."""

    title: str
    about: str
    rows: list[Row] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def verdict(ok: bool) -> str:
    """'met' or 'missed'."""
    return 'met' if ok else 'missed'


def ratio(a: float, b: float) -> str:
    """a / b as '1.23×', or '–' when b is zero or either is not finite."""
    if not (np.isfinite(a) and np.isfinite(b)) or b == 0:
        return '–'
    return f'{a / b:.2f}×'


def _cell(text: str) -> str:
    return text.replace('|', '\\|').replace('\n', ' ')


def render_part(part: Part) -> str:
    """The Markdown of one part: heading, description, table, notes."""
    lines = [f'### {part.title}', '', part.about, '',
             '| measure | target | figure | baseline (same run) | ratio | met / missed | note |',
             '|---|---|---|---|---|---|---|']
    lines += ['| ' + ' | '.join(_cell(c) for c in (r.measure, r.target, r.figure, r.baseline,
                                                   r.ratio, r.verdict, r.note)) + ' |'
              for r in part.rows]
    lines += [''] + [f'{n}\n' for n in part.notes]
    return '\n'.join(lines).rstrip() + '\n'


def previous_runs(old_text: str, intro: str = '') -> str:
    """The runs of an earlier RESULTS.md, newest first: its text without its title, without the
    intro when it is `intro` (this file's own), and without its 'Previous runs' heading lines,
    so the runs stay a flat list however often the file is rewritten."""
    lines = old_text.strip().splitlines()
    if lines and lines[0].startswith('# '):
        lines = lines[1:]
    text = '\n'.join(line for line in lines if line.strip() != PREVIOUS).strip()
    if intro.strip() and text.startswith(intro.strip()):
        text = text[len(intro.strip()):].strip()
    return text + '\n'


def render_results(title: str, intro: str, machine: Sequence[str], parts: Sequence[Part],
                   old_text: str = '') -> str:
    """The whole RESULTS.md: this run (machine, one table per part), then the earlier runs."""
    out = ['# Benchmark results', '', intro.strip(), '', f'## {title}', '']
    out += [f'- {m}' for m in machine] + ['']
    out += [render_part(p) for p in parts]
    if old_text.strip():
        out += [PREVIOUS, '', previous_runs(old_text, intro)]
    return '\n'.join(out).rstrip() + '\n'


# ---------------------------------------------------------------- the machine

def load_average() -> str:
    """The 1/5/15-minute load averages as '1.23 1.50 1.70'."""
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


def machine_lines(load_start: str, load_end: str) -> list[str]:
    """Cores, CPU model, load average, Python, ROS distribution and RMW, as Markdown items."""
    model = 'unknown'
    with contextlib.suppress(OSError):
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    rmw = os.environ.get('RMW_IMPLEMENTATION', '')
    try:
        import rclpy
        from rclpy.utilities import get_rmw_implementation_identifier
        rmw = rmw or get_rmw_implementation_identifier()
        rclpy_version = _version('rclpy')
    except Exception as exc:  # noqa: BLE001 - reported, not fatal
        rclpy_version = f'unavailable ({exc})'
        del exc
    else:
        del rclpy
    distro = os.environ.get('RW_ROS_DISTRO', 'jazzy')
    return [f'cores: {os.cpu_count()}, CPU: {model}',
            f'load average (1, 5, 15 min) at start: {load_start}; at end: {load_end}',
            f'Python {platform.python_version()}, ROS 2 {distro} (rclpy {rclpy_version}), '
            f'RMW {rmw}']


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version
    for name in (dist, f'ros-jazzy-{dist}', f'ros-kilted-{dist}', f'ros-{dist}'):
        with contextlib.suppress(PackageNotFoundError):
            return version(name)
    return '?'


# ---------------------------------------------------------------- processes

def ros_env(domain_id: int | None = None) -> dict[str, str]:
    """The environment for the benchmark's processes: this process's, local discovery."""
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    return env


class Proc:
    """A command in its own process (own session), its output in `log`; always stopped."""

    running: set[Proc] = set()

    def __init__(self, cmd: Sequence[str], log: Path, env: dict[str, str] | None = None) -> None:
        self.cmd = list(cmd)
        self.log = log
        self._out = open(log, 'wb')  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(self.cmd, stdout=self._out, stderr=subprocess.STDOUT,
                                     env=env or ros_env(), start_new_session=True)
        self.pid = self.proc.pid
        Proc.running.add(self)

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.proc.poll() is None

    def send(self, sig: int) -> None:
        """Send `sig` if it still runs."""
        if self.alive():
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(sig)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal, wait at most `timeout` s, then kill the process group; the exit status."""
        Proc.running.discard(self)
        self.send(sig)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(5.0)
        if not self._out.closed:
            self._out.close()
        return self.proc.returncode if self.proc.returncode is not None else -9

    def tail(self, n: int = 400) -> str:
        """The last `n` characters of its output, on one line."""
        with contextlib.suppress(OSError):
            if not self._out.closed:
                self._out.flush()
            return ' '.join(self.log.read_text(errors='replace')[-n:].split())
        return ''


def stop_all() -> None:
    """Stop every `Proc` still running (SIGINT, then SIGKILL of its group)."""
    for p in list(Proc.running):
        p.stop(timeout=5.0)


atexit.register(stop_all)


def helper(kind: str, *args: str) -> list[str]:
    """The command line of one of `_procs.py`'s processes."""
    return [sys.executable, str(PROCS), kind, *args]


def node_cmd(module: str, *ros_args: str) -> list[str]:
    """The command line of a node module (`rw_ros.nodes.wheel_node`) with ROS arguments."""
    return [sys.executable, '-m', module, '--ros-args', *ros_args]


def wait_until(predicate, timeout: float, interval: float = 0.1):  # noqa: ANN001, ANN201
    """Poll `predicate` until truthy (its value) or `timeout` s pass (None)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            return None
        time.sleep(interval)


# ---------------------------------------------------------------- /proc

def _stat_ticks(pid: int) -> int:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def rss_mb(pid: int) -> float:
    """Resident set size of a process, MB (VmRSS of /proc/PID/status)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


def descendants(pid: int) -> list[int]:
    """`pid` and every process below it (by the parent PID in /proc/*/stat)."""
    parents: dict[int, list[int]] = {}
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                ppid = int((entry / 'stat').read_text().rsplit(')', 1)[1].split()[1])
                parents.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += parents.get(p, [])
    return out


class Meter:
    """CPU share and RSS of processes between `start()` and `read()`."""

    def __init__(self, pids: Sequence[int]) -> None:
        self.pids = list(pids)
        self._t0 = 0.0
        self._ticks0: dict[int, int] = {}

    def start(self) -> Meter:
        """Take the first reading."""
        self._ticks0 = {p: _stat_ticks(p) for p in self.pids}
        self._t0 = time.monotonic()
        return self

    def read(self) -> tuple[float, float]:
        """(CPU share of one core in %, RSS in MB), summed over the processes."""
        ticks = sum(_stat_ticks(p) - self._ticks0[p] for p in self.pids)
        wall = time.monotonic() - self._t0
        return 100.0 * ticks * TICK_S / wall, sum(rss_mb(p) for p in self.pids)

    def read_each(self) -> dict[int, tuple[float, float]]:
        """Per process: (CPU share %, RSS MB)."""
        wall = time.monotonic() - self._t0
        return {p: (100.0 * (_stat_ticks(p) - self._ticks0[p]) * TICK_S / wall, rss_mb(p))
                for p in self.pids}


def cmdline(pid: int) -> str:
    """The command line of a process, spaces between arguments."""
    with contextlib.suppress(OSError):
        return Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
    return ''
