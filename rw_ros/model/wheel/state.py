"""The rotor's state as the step and its fast path share it, and the drive's noise stream.

`RotorState` is what one physics step changes (speed, angle, current, torques, works, the step
count); `Wheel` owns it, `FastPath` is handed it at construction and advances it as the regime
walk would. `NoiseStream` is the torque noise's draws, made a block at a time.
"""

from __future__ import annotations

import hashlib

import numpy as np

NOISE_BLOCK = 4096
"""Noise draws made at a time (numpy's generator is cheap per block, dear per call)."""


def stream_seed(seed: int, namespace: str) -> np.random.SeedSequence:
    """The noise stream of one wheel, from (seed, node namespace); stable across runs."""
    ns_key = int.from_bytes(hashlib.sha256(namespace.encode('utf-8')).digest()[:8], 'little')
    return np.random.SeedSequence([seed, ns_key])


def sensor_seed(seed: int, namespace: str) -> np.random.SeedSequence:
    """The tachometer's noise stream: a child of the wheel's, so the torque noise is unchanged."""
    return np.random.SeedSequence(stream_seed(seed, namespace).entropy, spawn_key=(1,))


class RotorState:
    """The rotor at the end of the last step: SI units, speed relative to the body."""

    __slots__ = ('alpha', 'friction_work', 'i', 'i_now', 'k', 'motor_work', 'tau_f_now',
                 'tau_m_now', 'th', 'w', 'w_before')

    def __init__(self) -> None:
        self.k = 0  # physics steps since start or reset
        self.w = self.w_before = 0.0  # speed and the one a step before, rad/s
        self.th = 0.0  # angle, unwrapped, rad
        self.i = self.i_now = 0.0  # driver state and the current reported, A
        self.tau_m_now = self.tau_f_now = 0.0  # motor and friction torque now, N·m
        self.motor_work = self.friction_work = 0.0  # ∫ τ ω dt since start or reset, J
        self.alpha = 0.0  # the body's angular acceleration along the wheel axis, rad/s²


class NoiseStream:
    """Standard normal draws of one wheel's noise stream, made `NOISE_BLOCK` at a time."""

    __slots__ = ('block', 'pos', 'rng')

    def __init__(self, seed: np.random.SeedSequence) -> None:
        self.reset(seed)

    def reset(self, seed: np.random.SeedSequence) -> None:
        """Restart the stream from `seed`, nothing drawn."""
        self.rng = np.random.default_rng(seed)
        self.block: list[float] = []
        self.pos = 0

    def refill(self) -> None:
        """Draw the next block once the current one is used up."""
        if self.pos >= len(self.block):
            self.block = self.rng.standard_normal(NOISE_BLOCK).tolist()
            self.pos = 0

    def next(self) -> float:
        """The next draw."""
        if self.pos >= len(self.block):
            self.block = self.rng.standard_normal(NOISE_BLOCK).tolist()
            self.pos = 0
        x = self.block[self.pos]
        self.pos += 1
        return x

    def skip(self, n: int) -> None:
        """Skip n draws, as n calls of `next` would."""
        while n > 0:
            self.refill()
            take = min(n, len(self.block) - self.pos)
            self.pos += take
            n -= take
