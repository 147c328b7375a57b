"""The closed loop's cost beside its floor (part 3 of the live benchmarks; issue 23, point 1).

`rw-ros launch config/closed_loop.yaml` (four wheels, the spacecraft pacing /clock at 100 Hz,
the controller at 10 Hz) is measured twice, on the nodes' default executor (rclpy's events
executor) and on SingleThreadedExecutor (`RW_ROS_EXECUTOR=single`), each process's CPU share
from /proc over the window, and the pace the loop held (the spacecraft's `periods_published`
on /diagnostics). The floor, measured in the same run: `_procs_loop.py`'s bare rclpy processes
with the loop's message counts and readers (four wheels publishing their three loop topics at
100 Hz, a spacecraft relaying five topics a period, a controller answering every tenth imu).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from _harness import Meter, Proc, Row, ratio, ros_env, verdict, wait_until
from _live import LOOP_YAML, START_S, Ctx, launch_cmd, launched, threads

FLOOR = Path(__file__).resolve().parent / '_procs_loop.py'
WHEELS = ('/rw1', '/rw2', '/rw3', '/rw4')
RATE_HZ = 100.0
"""The loop's period rate (config/closed_loop.yaml)."""


def _floor_cmd(kind: str, *args: str) -> list[str]:
    return [sys.executable, str(FLOOR), kind, *args]


def pace_of(path: Path, t_a: float, t_b: float) -> float:
    """The loop's pace over [t_a, t_b] (monotonic s) as a fraction of real time, from the
    `pace` probe's lines; NaN without two readings in the window."""
    try:
        rows = [tuple(map(float, line.split())) for line in path.read_text().splitlines()]
    except (OSError, ValueError):
        return float('nan')
    inside = [r for r in rows if t_a <= r[0] <= t_b]
    if len(inside) < 2 or inside[-1][0] <= inside[0][0]:
        return float('nan')
    (wa, pa), (wb, pb) = inside[0], inside[-1]
    return (pb - pa) / (wb - wa) / RATE_HZ


def measure_loop(ctx: Ctx, executor: str) -> tuple[dict[str, tuple[float, float]], float]:
    """Launch the loop with RW_ROS_EXECUTOR=`executor`; (CPU %, RSS MB) by role (and
    'launcher') over ctx.cost_s, and the pace held meanwhile."""
    env = ros_env()
    env['RW_ROS_EXECUTOR'] = executor
    out = ctx.name(f'pace_{executor}.txt')
    probe = Proc(_floor_cmd('pace', str(out)), ctx.name('pace.log'))
    proc = Proc(launch_cmd(LOOP_YAML), ctx.name(f'launch_{executor}.log'), env=env)
    try:
        roles = wait_until(lambda: launched(proc, 6), START_S, 0.25)
        if roles is None:
            raise RuntimeError(f'rw-ros launch did not start its six nodes: {proc.tail()}')
        if not wait_until(lambda: out.exists() and len(out.read_text().splitlines()) >= 2,
                          START_S, 0.25):
            raise RuntimeError(f'the loop published no periods: {proc.tail()}')
        time.sleep(3.0)
        meter = Meter([proc.pid, *roles.values()]).start()
        t_a = time.monotonic()
        time.sleep(ctx.cost_s)
        each = meter.read_each()
        t_b = time.monotonic()
        time.sleep(1.5)  # the diagnostics that closes the window
    finally:
        proc.stop()
        probe.stop()
    cost = {role: each[pid] for role, pid in roles.items()}
    cost['launcher'] = each[proc.pid]
    return cost, pace_of(out, t_a - 1.0, t_b + 1.5)


def measure_floor(ctx: Ctx) -> dict[str, float]:
    """The bare floor processes with the loop's counts: CPU % of 'spacecraft', 'controller'
    and of the four wheels together ('wheels') over ctx.cost_s."""
    procs = {'controller': Proc(_floor_cmd('controller', *WHEELS), ctx.name('fc.log')),
             'spacecraft': Proc(_floor_cmd('spacecraft', *WHEELS), ctx.name('fs.log'))}
    wheels = [Proc(_floor_cmd('wheel', ns, f'{RATE_HZ:g}'), ctx.name('fw.log'))
              for ns in WHEELS]
    try:
        every = [*procs.values(), *wheels]
        if not wait_until(lambda: all(threads(p.pid) >= 5 for p in every), START_S, 0.25):
            raise RuntimeError('the floor processes did not start: '
                               + '; '.join(p.tail(200) for p in every))
        time.sleep(5.0)  # discovery, then the relay runs
        for p in every:
            if not p.alive():
                raise RuntimeError(f'{p.cmd[2]} ended: {p.tail()}')
        meter = Meter([p.pid for p in every]).start()
        time.sleep(ctx.cost_s)
        each = meter.read_each()
    finally:
        for p in (*wheels, *procs.values()):
            p.stop()
    cost = {role: each[p.pid][0] for role, p in procs.items()}
    cost['wheels'] = sum(each[p.pid][0] for p in wheels)
    return cost


def _six(cost: dict[str, tuple[float, float]]) -> tuple[float, float]:
    six = [v for role, v in cost.items() if role != 'launcher']
    return sum(c for c, _ in six), sum(r for _, r in six)


def loop_rows(ctx: Ctx) -> list[Row]:
    """Part 3's rows of the loop: each node on the events executor beside its floor, the six
    together against the issue's 25 %, and the same loop on SingleThreadedExecutor."""
    floor = measure_floor(ctx)
    events_rss, pace_e = measure_loop(ctx, 'events')
    single_rss, pace_s = measure_loop(ctx, 'single')
    events = {role: c for role, (c, _) in events_rss.items()}
    single = {role: c for role, (c, _) in single_rss.items()}
    rss = {role: r for role, (_, r) in events_rss.items()}
    held = (f'pace {pace_e:.2f} of real time (events), {pace_s:.2f} (single): below 1 the '
            'loop was slowed by the machine and did fewer periods a second')
    rows = []
    for role in sorted(r for r in events if 'wheel_node' in r):
        rows.append(Row(f'loop: {role}', figure=f'{events[role]:.1f} %, {rss[role]:.0f} MB',
                        baseline=f'{floor["wheels"] / 4:.1f} % (bare wheel)',
                        ratio=ratio(events[role], floor['wheels'] / 4),
                        note=f'SingleThreadedExecutor: {single.get(role, float("nan")):.1f} %'))
    sc, ctl = events['spacecraft_node'], events['attitude_controller_node']
    rows.append(Row('loop: spacecraft_node', target='≤ 1.5× floor',
                    figure=f'{sc:.1f} %, {rss["spacecraft_node"]:.0f} MB',
                    baseline=f'{floor["spacecraft"]:.1f} % (bare relay)',
                    ratio=ratio(sc, floor['spacecraft']),
                    verdict=verdict(sc <= 1.5 * floor['spacecraft']),
                    note=f'SingleThreadedExecutor: {single["spacecraft_node"]:.1f} %'))
    rows.append(Row('loop: attitude_controller_node (10 Hz)', target='under 3 %',
                    figure=f'{ctl:.1f} %, {rss["attitude_controller_node"]:.0f} MB',
                    baseline=f'{floor["controller"]:.1f} % (bare node, same counts)',
                    ratio=ratio(ctl, floor['controller']),
                    verdict=verdict(ctl < 3.0),
                    note=f'SingleThreadedExecutor: {single["attitude_controller_node"]:.1f} %'))
    total, total_rss = _six(events_rss)
    single_total = _six(single_rss)[0]
    floor_total = floor['wheels'] + floor['spacecraft'] + floor['controller']
    rows.append(Row('loop: the six nodes together', target='at most 25 %',
                    figure=f'{total:.1f} %, {total_rss:.0f} MB',
                    baseline=f'{floor_total:.1f} % (the floor\'s six)',
                    ratio=ratio(total, floor_total), verdict=verdict(total <= 25.0),
                    note=f'SingleThreadedExecutor: {single_total:.1f} % '
                    f'(events / single {ratio(total, single_total)}); {held}'))
    rows.append(Row('loop: the launcher (rw-ros launch)',
                    figure=f'{events["launcher"]:.1f} %, {rss["launcher"]:.0f} MB'))
    return rows
