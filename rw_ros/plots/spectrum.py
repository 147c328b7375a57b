"""Jitter spectra: Welch amplitude spectra and speed waterfalls with scipy.signal.

Amplitudes are peak amplitudes of sinusoids (a component ``A cos(2π f t)`` shows as ``A`` at
``f``): the Welch power spectrum (``scaling='spectrum'``, one-sided) times two, square-rooted.
The default window is a flat top, because a GNC engineer reads amplitudes off these plots: its
worst-case error for a tone between two bins (`scalloping_error`) is a few tenths of a percent,
against 15 % for a Hann window. Every result carries what its plot must state: window, segment
length, overlap, bin width and equivalent noise bandwidth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import signal

WINDOW = 'flattop'


@dataclass(frozen=True)
class Spectrum:
    """A Welch amplitude spectrum: ``amplitude[..., i]`` (signal's unit) at ``freq_hz[i]``."""

    freq_hz: NDArray[np.float64]
    amplitude: NDArray[np.float64]
    window: str
    nperseg: int
    fs_hz: float
    averages: int

    @property
    def resolution_hz(self) -> float:
        """Bin spacing fs / nperseg, Hz."""
        return self.fs_hz / self.nperseg

    @property
    def enbw_hz(self) -> float:
        """Equivalent noise bandwidth of the window, Hz."""
        w = signal.get_window(self.window, self.nperseg)
        return float(self.fs_hz * np.sum(w * w) / np.sum(w) ** 2)

    def describe(self) -> str:
        """What the plot must state: method, window, segment, overlap, resolution, error."""
        return (f'Welch, {self.window} window, {self.nperseg} samples '
                f'({self.nperseg / self.fs_hz:.3g} s), 50 % overlap, {self.averages} averages; '
                f'bin {self.resolution_hz:.3g} Hz, ENBW {self.enbw_hz:.3g} Hz, '
                f'amplitude error ≤ {100 * scalloping_error(self.window, self.nperseg):.2g} %')


def scalloping_error(window: str = WINDOW, nperseg: int = 1024) -> float:
    """Worst relative amplitude error of a tone between two bins for ``window`` (0.1 = 10 %)."""
    w = signal.get_window(window, nperseg)
    n = np.arange(nperseg)
    gain = [abs(np.sum(w * np.exp(-2j * np.pi * d * n / nperseg)))
            for d in np.linspace(0.0, 0.5, 26)]
    return float(1.0 - min(gain) / gain[0])


def default_nperseg(n_samples: int) -> int:
    """Segment length: the largest power of two giving at least 7 averages at 50 % overlap."""
    if n_samples < 16:
        raise ValueError(f'{n_samples} samples: a spectrum needs at least 16')
    return max(16, 2 ** int(math.floor(math.log2(n_samples / 4))))


def _averages(n_samples: int, nperseg: int) -> int:
    return max(1, (n_samples - nperseg) // (nperseg // 2) + 1)


def amplitude_spectrum(x: NDArray[np.float64], fs_hz: float, nperseg: int | None = None,
                       window: str = WINDOW) -> Spectrum:
    """Welch amplitude spectrum of ``x`` (last axis time, sampled at ``fs_hz``), mean removed."""
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[-1]
    nperseg = min(n, nperseg or default_nperseg(n))
    f, p = signal.welch(x, fs_hz, window=window, nperseg=nperseg, noverlap=nperseg // 2,
                        detrend='constant', scaling='spectrum', axis=-1)
    return Spectrum(f, np.sqrt(2.0 * p), window, nperseg, float(fs_hz), _averages(n, nperseg))


@dataclass(frozen=True)
class Waterfall:
    """Amplitude against frequency and wheel speed: ``amplitude[j, i]`` at speed j, freq i."""

    freq_hz: NDArray[np.float64]
    speed_rad_s: NDArray[np.float64]
    amplitude: NDArray[np.float64]
    window: str
    nperseg: int
    fs_hz: float

    def describe(self) -> str:
        """Window, segment length and bin width, for the plot."""
        return (f'{self.window} window, {self.nperseg} samples '
                f'({self.nperseg / self.fs_hz:.3g} s) per line, 50 % overlap, '
                f'bin {self.fs_hz / self.nperseg:.3g} Hz')


def waterfall(x: NDArray[np.float64], speed_rad_s: NDArray[np.float64], fs_hz: float,
              nperseg: int | None = None, window: str = WINDOW) -> Waterfall:
    """Short-time amplitude spectra of ``x`` (rows, or components summed in power) by speed.

    ``x`` has shape (n,) or (k, n) (k components: the amplitudes are root-sum-squared);
    ``speed_rad_s`` (n,) gives each line its mean wheel speed.
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    n = x.shape[-1]
    nperseg = min(n, nperseg or max(16, 2 ** int(math.floor(math.log2(max(16, n / 40))))))
    f, t, p = signal.spectrogram(x, fs_hz, window=window, nperseg=nperseg,
                                 noverlap=nperseg // 2, detrend='constant', scaling='spectrum',
                                 mode='psd', axis=-1)
    amplitude = np.sqrt(2.0 * np.sum(p, axis=0)).T  # (segments, freq)
    t_samples = np.arange(n) / fs_hz
    half = nperseg / (2.0 * fs_hz)
    speeds = np.array([np.mean(speed_rad_s[(t_samples >= c - half) & (t_samples < c + half)])
                       for c in t])
    return Waterfall(f, speeds, amplitude, window, nperseg, float(fs_hz))


def is_sweep(speed_rad_s: NDArray[np.float64], threshold: float = 0.2) -> bool:
    """Whether the wheel speed swept: its range exceeds ``threshold`` of its largest magnitude."""
    s = np.abs(np.asarray(speed_rad_s, dtype=np.float64))
    top = float(np.max(s)) if s.size else 0.0
    return top > 0.0 and (top - float(np.min(s))) > threshold * top
