"""Speed of the physics core: the proposed model, every disturbance on, against a bare loop.

Issue 3's target: one wheel at 1 kHz physics runs at least 100× faster than real time (600 s
simulated in under 6 s). The machine is shared and noisy, so the run also times a bare Python
loop of the same step count (a baseline taken in the same run) and reports the ratio.

    python benchmarks/bench_core.py [--seconds 600] [--rate 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

from rw_ros.model import Wheel, config_from_flat

EVERYTHING_ON = {
    'model': 'proposed', 'physics_rate': 1000.0, 'publish_rate': 100.0,
    'friction.coulomb': 0.002, 'friction.static': 0.003, 'friction.viscous': 1e-6,
    'friction.stribeck_speed': 0.1, 'motor.max_current': 3.0, 'motor.driver_time_constant': 1e-3,
    'motor.speed_limit': 600.0, 'motor.speed_limit_gain': 18.05, 'wheel.max_speed': 680.0,
    'motor.ripple': 0.02, 'motor.cogging': 2e-4, 'motor.torque_noise': 1e-5,
    'motor.quiescent_power': 3.0, 'imbalance.static': 15e-6, 'imbalance.dynamic': 4e-6,
    'imbalance.static_phase': 0.3, 'wheel.position': (0.1, 0.0, 0.2),
    'wheel.axis': (0.0, 0.6, 0.8),
}


def run_wheel(seconds: float, rate_hz: float) -> tuple[float, int, float]:
    """Simulate `seconds` with a spin-up / reversal / coast profile; (wall s, steps, CPU s)."""
    config = config_from_flat({**EVERYTHING_ON, 'physics_rate': rate_hz})
    wheel = Wheel(config, '/bench')
    per_cycle = config.steps_per_publish
    cycles = round(seconds * config.publish_rate)
    third = cycles // 3
    t0 = time.perf_counter()
    c0 = time.process_time()
    for k in range(cycles):
        if k == 0:
            wheel.set_command('torque', 0.05)
        elif k == third:
            wheel.set_command('torque', -0.05)
        elif k == 2 * third:
            wheel.set_command('idle', 0.0)
        wheel.advance(per_cycle)
    return time.perf_counter() - t0, cycles * per_cycle, time.process_time() - c0


def bare_loop(steps: int) -> float:
    """A bare Python loop of `steps` float updates: the machine's baseline, wall s."""
    t0 = time.perf_counter()
    x = 0.0
    for _ in range(steps):
        x += 1e-3
    return time.perf_counter() - t0


def main() -> None:
    """Measure and print the core's real-time factor and its ratio to the bare loop."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=600.0, help='simulated time, s')
    parser.add_argument('--rate', type=float, default=1000.0, help='physics rate, Hz')
    parser.add_argument('--repeat', type=int, default=3, help='runs; the best is reported')
    args = parser.parse_args()
    best = None
    for _ in range(args.repeat):
        wall, steps, cpu = run_wheel(args.seconds, args.rate)
        base = bare_loop(steps)
        if best is None or wall < best[0]:
            best = (wall, steps, base, cpu)
    wall, steps, base, cpu = best
    factor = args.seconds / wall
    print(f'core, proposed model, every disturbance on, {args.rate:.0f} Hz physics, '
          f'{args.seconds:.0f} s simulated ({steps} steps)')
    print(f'  wall time            {wall:8.3f} s   ({1e6 * wall / steps:.2f} µs per step)')
    print(f'  real-time factor     {factor:8.1f} ×  (target ≥ 100 ×: '
          f'{"met" if factor >= 100.0 else "NOT met"})')
    print(f'  CPU time             {cpu:8.3f} s   (real-time factor on CPU time '
          f'{args.seconds / cpu:.1f} ×: less sensitive to a shared machine)')
    print(f'  bare loop, same steps {base:7.3f} s   → core / bare loop = {wall / base:.0f}')


if __name__ == '__main__':
    main()
