"""What a real wheel reports: a tachometer model of the measured speed and angle, and its faults.

Sampled once per output interval (a telemetry cycle of wheel_node, a row of ``rw-ros simulate``):

- pulses: `P` pulses per revolution; the count of pulse edges passed, floor(θ P / 2π) on the
  unwrapped angle, is carried between samples, so the speed is Δcount · 2π / (P T): the mean over
  the interval quantised to 2π/(P T), which is worst near zero speed (a wheel slower than one
  pulse per interval reads 0 or one pulse); the angle is the count's, 2π/P a step.
- white noise of standard deviation `speed_noise` rad/s on the speed;
- a latency of whole samples (the reading of `latency_cycles` samples ago);
- a tachometer fault on top: `frozen` holds the last reading, `bias` adds a constant, `noise`
  adds white noise; the true speed goes on.

With everything off (the default) the measured speed and angle are the true ones, bit for bit.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from rw_ros.model.wheel.parameters import FaultParams, SensorParams

_TWO_PI = 2.0 * math.pi


def pulse_count(angle_unwrapped_rad: float, pulses_per_rev: float) -> int:
    """Pulse edges passed at an unwrapped angle (rad), counted from 0 (negative backwards)."""
    return math.floor(angle_unwrapped_rad * pulses_per_rev / _TWO_PI)


class SpeedSensor:
    """The tachometer of one wheel: measured (speed rad/s, angle rad unwrapped) per sample."""

    def __init__(self, sensor: SensorParams, fault: FaultParams,
                 seed: np.random.SeedSequence) -> None:
        self._seed = seed
        self.configure(sensor, fault)
        self.reset(0.0, 0.0)

    def configure(self, sensor: SensorParams, fault: FaultParams) -> None:
        """Take new parameters, keeping the count, the delay line and the held reading."""
        old = getattr(self, '_fault', None)
        self._sensor = sensor
        self._fault = fault
        if old is not None and fault.tachometer == 'frozen' and old.tachometer != 'frozen':
            self._held = self._last
        latency = round(sensor.latency_cycles)
        if hasattr(self, '_delay') and self._delay.maxlen != latency + 1:
            self._delay = deque(self._delay, maxlen=latency + 1)
            while len(self._delay) < latency + 1:
                self._delay.appendleft(self._delay[0])

    def reset(self, angle_unwrapped_rad: float, speed_rad_s: float) -> None:
        """Restart at a state (the noise stream too); the delay line holds its reading."""
        self._rng = np.random.default_rng(self._seed)
        p = self._sensor.tachometer_pulses
        self._count = pulse_count(angle_unwrapped_rad, p) if p > 0.0 else 0
        first = self._quantised_angle(angle_unwrapped_rad), speed_rad_s
        self._delay = deque([first] * (round(self._sensor.latency_cycles) + 1),
                            maxlen=round(self._sensor.latency_cycles) + 1)
        self._last = self._held = (speed_rad_s, first[0])
        if self._fault.tachometer == 'frozen':
            self._held = self._last

    def _quantised_angle(self, angle_unwrapped_rad: float) -> float:
        p = self._sensor.tachometer_pulses
        if p <= 0.0:
            return angle_unwrapped_rad
        return pulse_count(angle_unwrapped_rad, p) * _TWO_PI / p

    def sample(self, angle_unwrapped_rad: float, speed_rad_s: float,
               interval_s: float) -> tuple[float, float]:
        """The reading at the end of an interval (s) that ends at this state: (rad/s, rad)."""
        s = self._sensor
        p = s.tachometer_pulses
        if p > 0.0 and interval_s > 0.0:
            count = pulse_count(angle_unwrapped_rad, p)
            speed = (count - self._count) * _TWO_PI / (p * interval_s)
            self._count = count
        else:
            speed = speed_rad_s
        if s.speed_noise > 0.0:
            speed += s.speed_noise * self._rng.standard_normal()
        self._delay.append((self._quantised_angle(angle_unwrapped_rad), speed))
        angle, speed = self._delay[0]
        f = self._fault
        if f.tachometer == 'frozen':
            return self._held
        if f.tachometer == 'bias':
            speed += f.tachometer_bias
        elif f.tachometer == 'noise':
            speed += f.tachometer_noise * self._rng.standard_normal()
        self._last = (speed, angle)
        return self._last

    def now(self, angle_unwrapped_rad: float, speed_rad_s: float) -> tuple[float, float]:
        """The reading without a new sample (the initial output): the delay line's oldest."""
        if self._fault.tachometer == 'frozen':
            return self._held
        angle, speed = self._delay[0]
        return speed, angle
