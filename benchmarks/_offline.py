"""Parts 5 and 6 of the benchmarks: offline throughput of the commands, and shutdown on signals.

Each part function takes the run's `Ctx` (from `_live`) and returns a `Part`.
"""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml
from _harness import Part, Proc, Row, helper, node_cmd, percentile, ratio, verdict, wait_until
from _live import LOOP_YAML, START_S, WHEEL, WHEEL_YAML, Ctx, launch_cmd, launched, threads
from bench_core import EVERYTHING_ON

BARE_LOOP = 'import sys\nx = 0.0\nfor _ in range(int(sys.argv[1])):\n    x += 1e-3\n'
"""The floor of throughput: a bare Python loop of one float update per step."""


def _nested(flat: dict[str, Any]) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    for name, value in flat.items():
        node = tree
        *groups, key = name.split('.')
        for g in groups:
            node = node.setdefault(g, {})
        node[key] = list(value) if isinstance(value, tuple) else value
    return tree


def timed(cmd: list[str], timeout: float) -> tuple[float, float]:
    """Run a command to its end; (wall s, CPU s of the child)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd[2:5])}: exit {done.returncode}: '
                           f'{" ".join((done.stderr or done.stdout)[-300:].split())}')
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def throughput(ctx: Ctx) -> Part:
    """`rw-ros simulate` and `rw-ros loop` as multiples of real time, against a bare loop."""
    sim_s, loop_s = 300.0, 120.0
    part = Part('5. Offline throughput',
                f'`rw-ros simulate` of one wheel with everything on (benchmarks/bench_core.py\'s '
                f'set: proposed model, every disturbance and limit, 1 kHz physics, 100 Hz rows), '
                f'{sim_s:g} s of a constant 0.05 N·m command to CSV; `rw-ros loop` on '
                f'config/closed_loop.yaml, {loop_s:g} s (four wheels at 1 kHz physics). Each '
                'command timed whole, best of two, less the same command for 0.01 s (its '
                'start-up: imports, loading, the file); the floor is a bare Python loop of one '
                'float update per physics step, in a process of its own.')
    params = ctx.name('everything_on.yaml')
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': _nested(EVERYTHING_ON)}}))
    cli = [sys.executable, '-m', 'rw_ros.cli']
    cases = [
        ('rw-ros simulate, one wheel, everything on', 150.0, sim_s, round(sim_s * 1000.0),
         [*cli, 'simulate', '--params-file', str(params), '--duration', f'{sim_s:g}',
          '--torque', '0.05', '--out', str(ctx.name('simulate.csv'))]),
        ('rw-ros loop, config/closed_loop.yaml', 200.0, loop_s, round(loop_s * 1000.0 * 4),
         [*cli, 'loop', '--params-file', str(LOOP_YAML), '--duration', f'{loop_s:g}']),
    ]
    for what, target, seconds, steps, cmd in cases:
        wall, cpu = min((timed(cmd, 600.0) for _ in range(2)), key=lambda r: r[0])
        at = cmd.index('--duration') + 1
        start_wall, start_cpu = min((timed([*cmd[:at], '0.01', *cmd[at + 1:]], 120.0)
                                     for _ in range(2)), key=lambda r: r[0])
        bare_wall, _ = min(timed([sys.executable, '-c', BARE_LOOP, str(steps)], 120.0)
                           for _ in range(2))
        net, net_cpu = wall - start_wall, cpu - start_cpu
        factor = seconds / net
        cause = ('missed on CPU time too: the work itself' if seconds / net_cpu < target else
                 'met on CPU time: wall time lost to the machine\'s load')
        part.rows.append(Row(what, target=f'at least {target:g}× real time',
                             figure=f'{factor:.1f}× ({net:.2f} s wall)',
                             baseline=f'{bare_wall:.3f} s for {steps} steps',
                             ratio=ratio(net, bare_wall), verdict=verdict(factor >= target),
                             note=f'{seconds / net_cpu:.1f}× on CPU time ({cause}); the '
                             f'whole command with its start-up ({start_wall:.2f} s) '
                             f'{seconds / wall:.1f}×'))
    part.rows.append(loop_floor(loop_s))
    return part


def loop_floor(seconds: float) -> Row:
    """What bounds `rw-ros loop`: its four wheels' fast-path steps alone, beside the bare loop
    (`_offline_split.py` in a process of its own), and where the rest of a wheel cycle goes."""
    done = subprocess.run([sys.executable, str(Path(__file__).with_name('_offline_split.py')),
                           '--params-file', str(LOOP_YAML), '--duration', f'{seconds:g}'],
                          capture_output=True, text=True, timeout=600.0)
    if done.returncode != 0:
        raise RuntimeError(f'_offline_split.py: {(done.stderr or done.stdout)[-300:]}')
    got = json.loads(done.stdout)
    parts = ', '.join(f'{name} {us:.0f}' for name, us in got['us_per_cycle'].items())
    cycle_us = got['duration_s'] / got['cycles'] * 1e6
    return Row('rw-ros loop\'s bound: its four wheels\' fast-path steps alone (real time over '
               'their CPU time)',
               figure=f'{got["fast_path_alone_factor"]:.0f}× ({got["fast_path_us_per_step"]:.2f} '
               'µs per physics step)',
               baseline=f'{got["bare_us_per_step"]:.3f} µs per step (bare loop)',
               ratio=ratio(got['fast_path_us_per_step'], got['bare_us_per_step']),
               note=f'the loop in-process, no start-up: {got["real_time_factor"]:.1f}× on CPU '
               f'time, {got["us_per_cycle_total"]:.0f} µs per {cycle_us / 1e3:g} ms wheel cycle, '
               f'of which (µs): {parts}; 200× allows {cycle_us / 200.0:.0f} µs')


def shutdown(ctx: Ctx) -> Part:
    """Seconds from SIGINT / SIGTERM to exit for every node and `rw-ros launch`."""
    repeat = 3
    part = Part('6. Shutdown: signal to exit',
                f'Each program started, given time to bring its DDS participant up (its thread '
                f'count), then signalled; seconds to its exit, median of {repeat}, exit status '
                'checked (0 expected). The floor: a bare rclpy node spinning (benchmarks/'
                '_procs.py bare_node).')
    programs = {
        'wheel_node': (node_cmd(WHEEL, '--params-file', str(WHEEL_YAML), '-r',
                                '__ns:=/stop'), 1),
        'spacecraft_node': (node_cmd('rw_ros.nodes.spacecraft_node', '--params-file',
                                     str(LOOP_YAML)), 1),
        'attitude_controller_node': (node_cmd('rw_ros.nodes.attitude_controller_node',
                                              '--params-file', str(LOOP_YAML)), 1),
        'rw-ros launch config/closed_loop.yaml': (launch_cmd(LOOP_YAML), 6),
    }
    for sig in (signal.SIGINT, signal.SIGTERM):
        floor, _ = stop_times(ctx, helper('bare_node'), 1, sig, repeat)
        for name, (cmd, n) in programs.items():
            got, codes = stop_times(ctx, cmd, n, sig, repeat)
            bad = [c for c in codes if c != 0]
            part.rows.append(Row(f'{name}, {sig.name}', target='under 1 s',
                                 figure=f'{got * 1e3:.0f} ms', baseline=f'{floor * 1e3:.0f} ms',
                                 ratio=ratio(got, floor), verdict=verdict(got < 1.0 and not bad),
                                 note=f'exit status {bad}' if bad else ''))
    return part


def stop_times(ctx: Ctx, cmd: list[str], nodes: int, sig: int, repeat: int
               ) -> tuple[float, list[int]]:
    """Median seconds from `sig` to exit over `repeat` starts of `cmd`, and the exit statuses."""
    times, codes = [], []
    for _ in range(repeat):
        proc = Proc(cmd, ctx.name('stop.log'))
        try:
            if not wait_until(lambda p=proc: (threads(p.pid) >= 5 if nodes == 1
                                              else launched(p, nodes)), START_S, 0.1):
                raise RuntimeError(f'{Path(cmd[-1]).name} did not start: {proc.tail()}')
            time.sleep(1.0)
            t0 = time.monotonic()
            proc.send(sig)
            try:
                codes.append(proc.proc.wait(20.0))
                times.append(time.monotonic() - t0)
            except subprocess.TimeoutExpired:
                codes.append(-9)
                times.append(float('inf'))
        finally:
            proc.stop(signal.SIGKILL, timeout=5.0)
    return percentile(times, 50), codes
