"""Parts 1-4 of the live benchmarks: telemetry seen from outside, latency, cost, scale.

Each part function takes the run's `Ctx` and returns a `Part` (its table); the runner
(`bench_system.py`) catches what a part raises and reports the part as failed.
"""

from __future__ import annotations

import collections
import json
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import _jitter_split as jitter_split
import numpy as np
import yaml
from _harness import (
    REPO,
    CycleStats,
    Meter,
    Part,
    Proc,
    Row,
    cmdline,
    cycle_stats,
    descendants,
    helper,
    node_cmd,
    percentile,
    ratio,
    ros_env,
    verdict,
    wait_until,
)

from rw_ros.nodes.cycle_probe import PROBE_ENV

WHEEL = 'rw_ros.nodes.wheel_node'
WHEEL_YAML = REPO / 'config' / 'wheel.yaml'
HIL_YAML = REPO / 'config' / 'wheel_hil_1khz.yaml'
LOOP_YAML = REPO / 'config' / 'closed_loop.yaml'
START_S = 90.0
"""Upper bound of any wait for processes to start publishing (the machine is shared)."""


@dataclass
class Ctx:
    """What the parts share: a scratch folder, durations, the run's deadline, results."""

    tmp: Path
    telemetry_s: float = 60.0
    cost_s: float = 20.0
    scale_s: float = 60.0
    loop_rate_s: float = 20.0
    steps: int = 200
    deadline: float = float('inf')
    cost: dict[str, tuple[float, float]] = field(default_factory=dict)
    n: int = 0

    def name(self, stem: str) -> Path:
        """A fresh path in the scratch folder."""
        self.n += 1
        return self.tmp / f'{self.n:03d}_{stem}'

    def left(self) -> float:
        """Seconds until the run's deadline."""
        return self.deadline - time.monotonic()


def rate_params(ctx: Ctx, rate_hz: float, physics_hz: float | None = None,
                speed_rad_s: float = 0.0) -> Path:
    """A params file overriding the wheel's publish rate (physics: 1 kHz, or the rate above)
    and its initial speed."""
    physics = physics_hz or max(1000.0, float(rate_hz))
    path = ctx.name(f'rate_{rate_hz:g}_{physics:g}_{speed_rad_s:g}.yaml')
    path.write_text(f'/**:\n  ros__parameters:\n    publish_rate: {float(rate_hz)!r}\n'
                    f'    physics_rate: {float(physics)!r}\n'
                    f'    wheel:\n      initial_speed: {float(speed_rad_s)!r}\n')
    return path


def wheel(ctx: Ctx, ns: str, rate_hz: float, physics_hz: float | None = None,
          speed_rad_s: float = 0.0, profile: Path | None = None,
          env: dict[str, str] | None = None) -> Proc:
    """wheel_node in namespace `ns` on config/wheel.yaml at `rate_hz` (as rate_params), and
    `profile` over them (a params file such as config/wheel_hil_1khz.yaml)."""
    extra = ('--params-file', str(profile)) if profile is not None else ()
    cmd = node_cmd(WHEEL, '--params-file', str(WHEEL_YAML), '--params-file',
                   str(rate_params(ctx, rate_hz, physics_hz, speed_rad_s)), *extra,
                   '-r', f'__ns:={ns}')
    return Proc(cmd, ctx.name(f'wheel{ns.replace("/", "_")}.log'), env)


def probed(path: Path) -> dict[str, str]:
    """The processes' environment with the cycle probe writing to `path`."""
    return {**ros_env(), PROBE_ENV: str(path)}


class Subscriber:
    """The separate subscriber process (`_procs.py sub`) of some JointState topics."""

    def __init__(self, ctx: Ctx, topics: list[str]) -> None:
        self.topics = topics
        self.out = ctx.name('sub')
        self.proc = Proc(helper('sub', str(self.out), *topics), ctx.name('sub.log'))

    def counts(self) -> dict[str, int]:
        """Messages per topic so far (from the process's count file)."""
        try:
            return json.loads(Path(str(self.out) + '.count').read_text())
        except (OSError, ValueError):
            return {}

    def wait_all(self, timeout: float = START_S) -> None:
        """Wait until every topic has delivered; raise naming the silent ones."""
        if not wait_until(lambda: len(self.counts()) == len(self.topics)
                          and all(self.counts().values()), timeout, 0.25):
            silent = [t for t in self.topics if not self.counts().get(t)]
            raise RuntimeError(f'no messages within {timeout:.0f} s on {", ".join(silent)}')

    def finish(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Stop the process; per topic its (stamps, arrivals) arrays."""
        self.proc.stop(signal.SIGINT, timeout=20.0)
        path = Path(str(self.out) + '.npz')
        if not path.exists():
            raise RuntimeError(f'the subscriber wrote no data: {self.proc.tail()}')
        data = np.load(path)
        return {str(t): (data[f's{i}'], data[f'a{i}']) for i, t in enumerate(data['topics'])}


def window(data: tuple[np.ndarray, np.ndarray], t_a: int, t_b: int) -> tuple[np.ndarray, ...]:
    """The (stamps, arrivals) that arrived between t_a and t_b (monotonic ns)."""
    stamps, arrivals = data
    keep = (arrivals >= t_a) & (arrivals <= t_b)
    return stamps[keep], arrivals[keep]


def measure(procs: list[Proc], subs: list[Subscriber], seconds: float, warmup: float = 3.0
            ) -> tuple[int, int, dict[int, tuple[float, float]]]:
    """Wait for every topic, let it settle, then measure `seconds`: the window (monotonic ns)
    and each process's (CPU %, RSS MB) over it."""
    for sub in subs:
        sub.wait_all()
    time.sleep(warmup)
    for p in procs:
        if not p.alive():
            raise RuntimeError(f'{p.cmd[2]} ended: {p.tail()}')
    meter = Meter([p.pid for p in procs]).start()
    t_a = time.monotonic_ns()
    time.sleep(seconds)
    t_b = time.monotonic_ns()
    return t_a, t_b, meter.read_each()


def stats_of(subs: list[Subscriber], t_a: int, t_b: int, rate_hz: float | dict[str, float]
             ) -> dict[str, CycleStats]:
    """Stop the subscribers; the statistics of each of their topics in the window (`rate_hz`
    one rate for all, or per topic)."""
    return {t: cycle_stats(*window(d, t_a, t_b),
                           rate_hz[t] if isinstance(rate_hz, dict) else rate_hz)
            for sub in subs for t, d in sub.finish().items()}


def fmt_stats(s: CycleStats) -> dict[str, str]:
    """The figures of one topic as table cells."""
    return {'cycles': f'{s.received} / {s.expected}',
            'missed': f'{s.lost} lost, {s.doubled} doubled',
            'late': f'{s.late}',
            'rate': f'{s.rate_error:+.1e}',
            'jitter': f'{s.jitter_p50_ms:.3f} / {s.jitter_p99_ms:.3f} / {s.jitter_max_ms:.2f} ms'}


# ---------------------------------------------------------------- part 1

FLOOR_TOO = ('the floor misses too in the same run: the machine and the receiving side, not '
             'wheel_node alone')

def telemetry(ctx: Ctx) -> Part:
    """wheel_node at 100, 500, 1000 Hz against a bare publisher, both seen from outside."""
    part = Part('1. Telemetry seen from another process',
                f'wheel_node (config/wheel.yaml) at each rate for {ctx.telemetry_s:g} s, '
                '`joint_states` received by a separate subscriber process (arrival '
                '`time.monotonic_ns()` in the callback, cycle index from the header stamp); '
                'the floor is a bare rclpy process publishing five topics of the same types on '
                'absolute deadlines at the same rate, run at the same time, received by a '
                'subscriber process of its own. Missed: a cycle never received; late: received '
                'more than one period behind the straight schedule fitted under the arrivals '
                '(the node, its DDS path and the subscriber all add to it). Jitter: |arrival '
                'interval − period|, p50 / p99 / max.')
    for rate in (100.0, 500.0, 1000.0):
        tag = f'{rate:g}'
        probes = {x: ctx.name(f'probe_{x}{tag}.npy') for x in 'wb'}
        node = wheel(ctx, f'/w{tag}', rate, env=probed(probes['w']))
        bare = Proc(helper('pub', f'/b{tag}', tag), ctx.name('pub.log'), probed(probes['b']))
        subs = [Subscriber(ctx, [f'/{x}{tag}/joint_states']) for x in 'wb']
        try:
            t_a, t_b, cost = measure([node, bare], subs, ctx.telemetry_s)
            got = stats_of(subs, t_a, t_b, rate)
        finally:
            for p in (*(s.proc for s in subs), node, bare):
                p.stop()
        w, b = got[f'/w{tag}/joint_states'], got[f'/b{tag}/joint_states']
        ctx.cost[f'wheel {tag}'], ctx.cost[f'bare {tag}'] = cost[node.pid], cost[bare.pid]
        fw, fb = fmt_stats(w), fmt_stats(b)
        at_1k = rate == 1000.0
        part.rows += [
            Row(f'{tag} Hz: cycles received / expected', figure=fw['cycles'],
                baseline=fb['cycles']),
            Row(f'{tag} Hz: missed (never received) or doubled cycles',
                target='0' if at_1k else '–', figure=fw['missed'], baseline=fb['missed'],
                verdict=verdict(w.missed + w.doubled == 0) if at_1k else '–',
                note=FLOOR_TOO if w.missed and b.missed else ''),
            Row(f'{tag} Hz: cycles received more than a period late', figure=fw['late'],
                baseline=fb['late'], ratio=ratio(w.late, b.late)),
            Row(f'{tag} Hz: long-run rate error', target='below 1e-4', figure=fw['rate'],
                baseline=fb['rate'], ratio=ratio(abs(w.rate_error), abs(b.rate_error)),
                verdict=verdict(abs(w.rate_error) < 1e-4),
                note=FLOOR_TOO if abs(w.rate_error) >= 1e-4 <= abs(b.rate_error) else ''),
            Row(f'{tag} Hz: arrival jitter p50 / p99 / max', target='p99 ≤ 1.5× floor',
                figure=fw['jitter'], baseline=fb['jitter'],
                ratio=ratio(w.jitter_p99_ms, b.jitter_p99_ms) + ' (p99)',
                verdict=verdict(w.jitter_p99_ms <= 1.5 * b.jitter_p99_ms)),
            jitter_row(tag, probes, (t_a, t_b), rate, (w, b)),
        ]
    return part


def jitter_row(tag: str, probes: dict[str, Path], span: tuple[int, int], rate: float,
               seen: tuple[CycleStats, CycleStats]) -> Row:
    """The jitter's cause: each loop's own probe beside the arrival jitter its subscriber saw."""
    try:
        w, b = (jitter_split.split(probes[x], *span, rate) for x in 'wb')
    except (OSError, ValueError) as err:
        return Row(f'{tag} Hz: where the jitter comes from (cycle probe)',
                   note=f'no probe: {err}')
    share = [s.sent_jitter_p99_ms / c.jitter_p99_ms if c.jitter_p99_ms else float('nan')
             for s, c in zip((w, b), seen, strict=True)]
    return Row(f'{tag} Hz: where the jitter comes from (cycle probe, p50 / p99)',
               figure=jitter_split.text(w), baseline=jitter_split.text(b),
               ratio=ratio(w.sent_jitter_p99_ms, b.sent_jitter_p99_ms) + ' (sent p99)',
               note=f'sent jitter p99 is {share[0]:.0%} of the arrival jitter p99 (wheel), '
                    f'{share[1]:.0%} (floor); the rest is the transport\'s and the receiver\'s')


# ---------------------------------------------------------------- part 2

def latency(ctx: Ctx) -> Part:
    """cmd/torque step to the first joint_states showing it, wheel_node against a bare echo."""
    part = Part('2. Latency: `cmd/torque` step to the first telemetry that shows it',
                f'A separate process publishes {ctx.steps} torque steps (±0.02 N·m, 30–70 ms '
                'apart, each after a random sleep of up to a period off its executor, so at '
                'random phases to the cycle) and times each to the first `joint_states` whose '
                'effort has the new sign. The floor: a bare rclpy process echoing each command at'
                ' once as a JointState (transport only, no period to wait for). A command acts '
                'from the first physics step that starts after it arrives (a zero-order hold at '
                'physics_rate): with physics_rate = publish_rate that is the next cycle, one '
                'period more than with finer steps. From rest the steps keep the wheel in the '
                'Stribeck band, where the core integrates numerically (a dearer cycle); a HIL '
                'wheel usually spins at a bias speed, the last row. benchmarks/_latency_split.py '
                'splits each latency at the stamp of the cycle that shows it '
                '(benchmarks/CPU_PROFILE.md).')
    floor = run_steps(ctx, Proc(helper('echo', '/echo'), ctx.name('echo.log')), '/echo')
    fb = f'{floor[0] * 1e3:.2f} / {floor[1] * 1e3:.2f} ms'
    for rate, physics, speed in ((100.0, 1000.0, 0.0), (1000.0, 1000.0, 0.0),
                                 (1000.0, 10000.0, 0.0), (1000.0, 10000.0, 50.0)):
        tag = f'{rate:g}_{physics:g}_{speed:g}'
        got = run_steps(ctx, wheel(ctx, f'/l{tag}', rate, physics, speed), f'/l{tag}',
                        1.0 / rate)
        target_s = 1.0 / rate + 1e-3
        part.rows.append(Row(f'wheel_node at {rate:g} Hz, physics {physics:g} Hz, from '
                             f'{speed:g} rad/s: p50 / p99',
                             target=f'p50 ≤ {target_s * 1e3:g} ms (one period + 1 ms)',
                             figure=f'{got[0] * 1e3:.2f} / {got[1] * 1e3:.2f} ms', baseline=fb,
                             ratio=ratio(got[0], floor[0]) + ' (p50)',
                             verdict=verdict(got[0] <= target_s), note=got[2]))
    return part


def run_steps(ctx: Ctx, target: Proc, ns: str, period_s: float = 1e-3
              ) -> tuple[float, float, str]:
    """Step the torque of `ns` from a separate process, each at a random phase within one
    period; (p50 s, p99 s, note)."""
    out = ctx.name('step')
    stepper = Proc(helper('step', ns, str(out), str(ctx.steps), '0.03', repr(period_s)),
                   ctx.name('step.log'))
    try:
        if stepper.proc.wait(60.0 + ctx.steps * 0.2) != 0:
            raise RuntimeError(f'the stepper failed: {stepper.tail()}')
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError('the stepper did not finish in time') from exc
    finally:
        stepper.stop()
        target.stop()
    result = json.loads(Path(str(out) + '.json').read_text())
    if 'error' in result:
        raise RuntimeError(result['error'])
    lat = result['latency_s']
    if len(lat) < ctx.steps // 2:
        raise RuntimeError(f'only {len(lat)} of {ctx.steps} steps seen')
    note = f'{len(lat)} steps' + (f', {result["timeouts"]} not seen within 1 s'
                                  if result['timeouts'] else '')
    return percentile(lat, 50), percentile(lat, 99), note


# ---------------------------------------------------------------- part 3

def hil_cost(ctx: Ctx) -> list[Row]:
    """A 1 kHz wheel on the HIL profile beside the same wheel at its default rates and the bare
    1 kHz floor, all three measured at once, each heard by a subscriber as in part 1."""
    procs = {'hil': wheel(ctx, '/hil', 1000.0, profile=HIL_YAML),
             'all': wheel(ctx, '/all', 1000.0),
             'bare': Proc(helper('pub', '/hilb', '1000'), ctx.name('pub.log'))}
    subs = [Subscriber(ctx, [f'/{ns}/joint_states']) for ns in ('hil', 'all', 'hilb')]
    try:
        _, _, each = measure(list(procs.values()), subs, ctx.cost_s)
    finally:
        for p in (*(s.proc for s in subs), *procs.values()):
            p.stop()
    (h, hr), (a, ar), (b, br) = (each[procs[k].pid] for k in ('hil', 'all', 'bare'))
    floor = f'{b:.1f} %, {br:.0f} MB'
    return [
        Row('wheel_node at 1000 Hz, HIL profile (config/wheel_hil_1khz.yaml), at once with the '
            'next row and the floor', figure=f'{h:.1f} %, {hr:.0f} MB', baseline=floor,
            ratio=ratio(h, b), note=f'{ratio(h, a)} the same wheel with every topic at 1 kHz'),
        Row('wheel_node at 1000 Hz, every topic at 1 kHz (the default), at once with the HIL '
            'row and the floor', figure=f'{a:.1f} %, {ar:.0f} MB', baseline=floor,
            ratio=ratio(a, b)),
    ]


def launch_cmd(params: Path) -> list[str]:
    """The command line of `rw-ros launch FILE`."""
    return [sys.executable, '-m', 'rw_ros.cli', 'launch', str(params)]


def launched(proc: Proc, n: int) -> dict[str, int] | None:
    """The launcher's node processes by role ('/rw1 wheel_node', ...) once all `n` have their
    DDS threads up; None before."""
    roles: dict[str, int] = {}
    for pid in descendants(proc.pid)[1:]:
        line = cmdline(pid)
        m = re.search(r'rw_ros\.nodes\.(\w+)', line)
        if m and threads(pid) >= 5:
            ns = re.search(r'__ns:=(\S+)', line)
            roles[f'{ns.group(1) if ns and ns.group(1) != "/" else ""} {m.group(1)}'.strip()] = pid
    return roles if len(roles) == n else None


def threads(pid: int) -> int:
    """The thread count of a process (a started DDS participant has several); 0 if gone."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('Threads:'):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def cost(ctx: Ctx) -> Part:
    """CPU and RSS of one wheel (from part 1), and of every node of the four-wheel loop."""
    part = Part('3. Cost: CPU share of one core and RSS',
                'One wheel_node at 100 Hz and 1 kHz as measured in part 1 (while its floor and '
                'the subscriber ran beside it); the floor is part 1\'s bare rclpy process '
                'publishing five topics on absolute deadlines at the same rate. The loop: '
                f'`rw-ros launch config/closed_loop.yaml` measured {ctx.cost_s:g} s per '
                'process on the nodes\' default executor (rclpy\'s events executor) and again '
                'on SingleThreadedExecutor (`RW_ROS_EXECUTOR=single`, in the note column); its '
                'floor (`benchmarks/_procs_loop.py`, run just before) is bare rclpy processes '
                'with the loop\'s message counts and readers: four wheels publishing wrench, '
                'momentum and joint_states at 100 Hz, a spacecraft relaying imu, '
                'angular_momentum, accel, status and /clock once per period, a controller '
                'answering every tenth imu. The HIL '
                'rows: a 1 kHz wheel on config/wheel_hil_1khz.yaml (joint_states, momentum, '
                'reaction_torque, wrench at 1 kHz; status, imbalance, truth at 10 Hz, '
                'temperature at 1 Hz), the same wheel at its default rates and a bare 1 kHz '
                f'5-topic publisher, run together for {ctx.cost_s:g} s, each heard by a '
                'subscriber process.',
                notes=['Where a wheel\'s busy time goes: the profile in part 3b.'])
    targets = {'100': ('under 3 %', 3.0), '1000': ('under 20 %', 20.0)}
    for tag, (text, limit) in targets.items():
        w, b = ctx.cost.get(f'wheel {tag}'), ctx.cost.get(f'bare {tag}')
        if w is None or b is None:
            part.rows.append(Row(f'wheel_node at {tag} Hz', verdict='failed: part 1 did not '
                                 'measure it'))
            continue
        part.rows.append(Row(f'wheel_node at {tag} Hz', target=text,
                             figure=f'{w[0]:.1f} %, {w[1]:.0f} MB',
                             baseline=f'{b[0]:.1f} %, {b[1]:.0f} MB', ratio=ratio(w[0], b[0]),
                             verdict=verdict(w[0] < limit)))
    part.rows += hil_cost(ctx)
    from _loop_cost import loop_rows  # it builds on this module's launch helpers

    part.rows += loop_rows(ctx)
    return part


def profile(ctx: Ctx) -> Part:
    """A py-spy profile of wheel_node at 1 kHz: where its busy time goes."""
    seconds = min(15.0, ctx.cost_s)
    part = Part('3b. Profile of wheel_node at 1 kHz (py-spy)',
                f'py-spy (requirements-bench.txt) sampling wheel_node at 200 Hz for {seconds:g} '
                's, non-blocking, samples waiting for the next cycle dropped: the share of its '
                'busy samples in which each function is on the stack (inclusive) and at its '
                'top (self).')
    node = wheel(ctx, '/prof', 1000.0)
    out = ctx.name('profile.txt')
    try:
        if not wait_until(lambda: threads(node.pid) >= 5, START_S, 0.25):
            raise RuntimeError(f'wheel_node did not start: {node.tail()}')
        time.sleep(3.0)
        spy = subprocess.run([str(Path(sys.executable).parent / 'py-spy'), 'record', '--pid',
                              str(node.pid), '--duration', f'{seconds:g}', '--rate', '200',
                              '--nonblocking', '--format', 'raw', '--output', str(out)],
                             capture_output=True, text=True, timeout=seconds + 60.0)
        if spy.returncode != 0 or not out.exists():
            raise RuntimeError(f'py-spy failed: {(spy.stderr or spy.stdout)[-300:]}')
    finally:
        node.stop()
    incl, self_, total = collapsed(out.read_text())
    for fn, n in [kv for kv in incl.most_common() if not PLUMBING.search(kv[0])][:14]:
        part.rows.append(Row(fn, figure=f'{100 * n / total:.0f} % incl., '
                             f'{100 * self_.get(fn, 0) / total:.0f} % self'))
    part.notes.append(f'{total} busy samples. Top self: ' + ', '.join(
        f'{fn} {100 * n / total:.0f} %' for fn, n in self_.most_common(6)) + '.')
    return part


def collapsed(text: str) -> tuple[collections.Counter, collections.Counter, int]:
    """From py-spy's raw (collapsed-stack) output: inclusive and self samples per function."""
    incl: collections.Counter = collections.Counter()
    self_: collections.Counter = collections.Counter()
    total = 0
    for line in text.splitlines():
        stack, _, count = line.rpartition(' ')
        if not stack or not count.isdigit():
            continue
        frames = [_function(f) for f in stack.split(';')]
        if IDLE.search(frames[-1]):
            continue  # waiting for the next cycle: idle, though py-spy sees a thread running
        n = int(count)
        total += n
        for fn in set(frames):
            incl[fn] += n
        self_[frames[-1]] += n
    return incl, self_, max(total, 1)


IDLE = re.compile(r'^(Condition\.wait|Event\.wait|sleep|Executor\._wait_for_ready_callbacks) ')
"""Leaf functions of a waiting thread (py-spy sees a thread in a timed lock wait or in rclpy's
C wait-set call as running)."""
PLUMBING = re.compile(r'\((threading\.py|<frozen runpy>|runtime\.py)\)$|^(<module>|main) ')
"""Frames every busy sample shares (thread start, module entry, the node runtime): left out of
the table."""


def _function(frame: str) -> str:
    """'advance (rw_ros/model/wheel/wheel.py:120)' -> 'advance (wheel.py)'."""
    m = re.match(r'(.*?) \((.*?)(?::\d+)?\)$', frame.strip())
    return f'{m.group(1)} ({Path(m.group(2)).name})' if m else frame.strip()


# ---------------------------------------------------------------- part 4

def scale(ctx: Ctx) -> Part:
    """Wheels at 100 Hz, four more at each step, until one misses a cycle in the window."""
    part = Part('4. Scale',
                f'Wheels (one wheel_node process each, config/wheel.yaml) at 100 Hz, four more '
                f'at each step; each step holds {ctx.scale_s:g} s, all wheels\' `joint_states` '
                'received by one subscriber process; a step passes with no cycle missed or '
                'doubled on any wheel. Then the four-wheel closed loop (`rw-ros launch`, '
                f'config/closed_loop.yaml with the wheels\' and the spacecraft\'s publish rate '
                f'raised), {ctx.loop_rate_s:g} s per rate, the four wheels\' `joint_states`.')
    rate_row = loop_rate(ctx)  # bounded; the wheels then take the rest of the budget
    wheels: list[Proc] = []
    held, failed_at, why = 0, None, ''
    try:
        while ctx.left() > ctx.scale_s + 90.0:
            n = len(wheels) + 4
            wheels += [wheel(ctx, f'/s{i}', 100.0) for i in range(len(wheels), n)]
            sub = Subscriber(ctx, [f'/s{i}/joint_states' for i in range(n)])
            try:
                t_a, t_b, each = measure([*wheels, sub.proc], [sub], ctx.scale_s)
                got = stats_of([sub], t_a, t_b, 100.0)
            finally:
                sub.proc.stop()
            bad = {t: s for t, s in got.items() if s.missed or s.doubled}
            sub_cpu = each.pop(sub.proc.pid)[0]
            cpu = sum(c for c, _ in each.values())
            if bad:
                failed_at = n
                worst = max(bad.items(), key=lambda kv: kv[1].missed + kv[1].doubled)
                why = (f'{len(bad)} of {n} wheels missed cycles (worst {worst[0]}: '
                       f'{fmt_stats(worst[1])["missed"]}); the wheels used {cpu:.0f} % of a '
                       f'core, the subscriber {sub_cpu:.0f} %')
                break
            held = n
            late = sum(s.late for s in got.values())
            why = (f'{n} wheels used {cpu:.0f} % of a core together, the subscriber '
                   f'{sub_cpu:.0f} %; {late} cycles arrived more than a period late')
    finally:
        for p in wheels:
            p.stop(timeout=5.0)
    limit = (f'failed at {failed_at}: {why}' if failed_at else
             f'stopped at {held} by the time budget; {why}')
    part.rows.append(Row('wheels holding 100 Hz with no missed cycle', target='at least 12',
                         figure=str(held), verdict=verdict(held >= 12), note=limit))
    part.rows.append(rate_row)
    return part


def loop_params(ctx: Ctx, rate_hz: float) -> Path:
    """config/closed_loop.yaml with the wheels' and the spacecraft's publish rate at `rate_hz`."""
    tree = yaml.safe_load(LOOP_YAML.read_text())
    tree['/**/wheel_node']['ros__parameters']['publish_rate'] = float(rate_hz)
    tree['/spacecraft_node']['ros__parameters']['publish_rate'] = float(rate_hz)
    path = ctx.name(f'loop_{rate_hz:g}.yaml')
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


def loop_rate(ctx: Ctx) -> Row:
    """The fastest publish rate at which the launched four-wheel loop misses no cycle."""
    best, notes = 0.0, []
    for rate in (100.0, 200.0, 500.0, 1000.0):
        if ctx.left() < ctx.loop_rate_s + 120.0:
            notes.append(f'{rate:g} Hz not tried (time budget)')
            break
        proc = Proc(launch_cmd(loop_params(ctx, rate)), ctx.name('launch.log'))
        sub = Subscriber(ctx, [f'/rw{i}/joint_states' for i in range(1, 5)])
        try:
            t_a, t_b, each = measure([sub.proc], [sub], ctx.loop_rate_s)
            got = stats_of([sub], t_a, t_b, rate)
        finally:
            sub.proc.stop()
            proc.stop()
        missed = sum(s.missed + s.doubled for s in got.values())
        if missed:
            worst = max(got.items(), key=lambda kv: kv[1].missed + kv[1].doubled)
            notes.append(f'{rate:g} Hz: {missed} missed (worst {worst[0]}: '
                         f'{fmt_stats(worst[1])["missed"]}; the subscriber used '
                         f'{each[sub.proc.pid][0]:.0f} % of a core)')
            break
        best = rate
        notes.append(f'{rate:g} Hz held ({sum(s.late for s in got.values())} cycles more '
                     'than a period late)')
    return Row('four-wheel closed loop: fastest rate in real time, no missed cycle',
               figure=f'{best:g} Hz' if best else 'none', verdict='–', note='; '.join(notes))
