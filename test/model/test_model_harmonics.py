"""Harmonic imbalance jitter (doc/model.md §5, Masterson) and the imbalance switch (issue 11).

At a constant speed Ω, harmonic i of a set adds C_i Ω² û(h_i θ + α_i) with θ = θ0 + Ω t: its
e1 component is C_i Ω² cos(h_i Ω t + h_i θ0 + α_i), a line at h_i Ω / 2π Hz. The spectrum
(scipy.signal through rw_ros.plots.spectrum) and a least-squares fit of each line check amplitude
and phase; the wrench (impulse over a period / period) is checked against its integral.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rw_ros.model.wheel import Output, Wheel
from rw_ros.model.wheel.imbalance import radial_basis
from rw_ros.model.wheel.parameters import WHEEL
from rw_ros.params.errors import ParameterError
from rw_ros.params.loader import read_params_file
from rw_ros.plots.spectrum import amplitude_spectrum

pytestmark = pytest.mark.filterwarnings('error')

REPO = Path(__file__).resolve().parents[2]
PRESETS = REPO / 'config' / 'presets'
H = 'imbalance.harmonics.'


def harmonics(force: list[tuple[float, float, float]] = (),
              torque: list[tuple[float, float, float]] = ()) -> dict[str, list[float]]:
    """The flat harmonic parameters of (h, C, α) terms."""
    out = {}
    for kind, terms in (('force', force), ('torque', torque)):
        for i, what in enumerate(('numbers', 'coefficients', 'phases')):
            out[f'{H}{kind}_{what}'] = [float(t[i]) for t in terms]
    return out


def spinning(speed: float, flat: dict[str, Any], physics_rate: float = 4000.0) -> Wheel:
    """An ideal (frictionless) wheel at a constant speed: θ = θ0 + Ω t exactly."""
    return Wheel(WHEEL.from_flat({'model': 'ideal', 'wheel.initial_speed': speed,
                                  'physics_rate': physics_rate, 'publish_rate': 100.0, **flat}))


def samples(w: Wheel, seconds: float, steps: int = 1) -> list[Output]:
    """Outputs every `steps` physics steps for `seconds`."""
    return [w.advance(steps) for _ in range(round(seconds * w.config.physics_rate / steps))]


def fit_line(t: np.ndarray, x: np.ndarray, freqs: list[float]) -> list[tuple[float, float]]:
    """(amplitude, phase) of A cos(2π f t + φ) per frequency, by linear least squares."""
    cols = []
    for f in freqs:
        cols += [np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)]
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), x, rcond=None)
    return [(math.hypot(a, b), math.atan2(-b, a)) for a, b in zip(coef[::2], coef[1::2],
                                                                  strict=True)]


FORCE = [(2.0, 3e-6, 0.4), (5.5, 1e-6, -1.2), (9.25, 5e-7, 2.0)]
TORQUE = [(3.0, 2e-7, 0.9), (7.5, 1e-7, -0.3)]


def test_each_harmonic_is_a_line_at_h_omega_with_amplitude_c_omega_squared() -> None:
    """Force and torque spectra show each term at h Ω/2π with C Ω², phases honoured; the
    fundamental (U_s, U_d) is there beside them."""
    omega, theta0 = 2 * math.pi * 10.0, 0.3  # 10 rev/s: lines at 20, 55, 92.5 Hz (force)
    us, ud = 2e-6, 4e-7
    w = spinning(omega, {'wheel.initial_angle': theta0, 'imbalance.static': us,
                         'imbalance.dynamic': ud, **harmonics(FORCE, TORQUE)})
    outs = samples(w, 8.0, 4)  # 1 kHz
    t = np.array([o.time_s for o in outs])
    e1, _ = radial_basis(np.array([0.0, 0.0, 1.0]))
    fx = np.array([o.imbalance_force_body for o in outs]) @ e1
    tx = np.array([o.imbalance_torque_body for o in outs]) @ e1
    for x, terms, fundamental in ((fx, FORCE, us), (tx, TORQUE, ud)):
        terms = [(1.0, fundamental, 0.0), *terms]
        spec = amplitude_spectrum(x, 1000.0, nperseg=4000)
        for h, c, _ in terms:
            f = h * omega / (2 * math.pi)
            k = int(np.argmin(abs(spec.freq_hz - f)))
            assert spec.amplitude[k] == pytest.approx(c * omega**2, rel=0.01), (h, f)
        lines = fit_line(t, x, [h * omega / (2 * math.pi) for h, _, _ in terms])
        for (h, c, alpha), (amp, phase) in zip(terms, lines, strict=True):
            assert amp == pytest.approx(c * omega**2, rel=1e-9)
            assert math.remainder(phase - (h * theta0 + alpha), 2 * math.pi) == pytest.approx(
                0.0, abs=1e-9)


@pytest.mark.parametrize('physics_rate', [1000.0, 4000.0])
def test_the_wrench_is_the_impulse_of_each_harmonic_over_the_period(physics_rate: float) -> None:
    """Averaged over a period T, a term gives C Ω² sinc(h Ω T/2) û(h θ_mid + α): the impulse
    integral in closed form, at any physics rate (the sweep of each step is integrated)."""
    omega, theta0, period = 150.0, 0.2, 0.01
    w = spinning(omega, {'wheel.initial_angle': theta0, **harmonics(FORCE, TORQUE)},
                 physics_rate)
    e1, e2 = radial_basis(np.array([0.0, 0.0, 1.0]))
    n = w.config.steps_per_publish
    for k in range(1, 40):
        out = w.advance(n)
        mid = theta0 + omega * period * (k - 0.5)
        for terms, got in ((FORCE, out.wrench_force_body),
                           (TORQUE, out.wrench_torque_body)):
            want = np.zeros(3)
            for h, c, alpha in terms:
                x = h * omega * period / 2
                arg = h * mid + alpha
                want += c * omega**2 * math.sin(x) / x * (math.cos(arg) * e1 + math.sin(arg) * e2)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * np.abs(want).max())


def test_zero_coefficients_give_exactly_the_fundamental() -> None:
    """Harmonic numbers with zero coefficients change nothing, bit for bit (and the fast path,
    taken without harmonics, is taken again)."""
    base = {'model': 'proposed', 'friction.coulomb': 0.002, 'friction.viscous': 1e-5,
            'imbalance.static': 15e-6, 'imbalance.dynamic': 4e-6, 'wheel.position': [0.1, 0, 0]}
    zeros = harmonics([(3.0, 0.0, 1.0), (7.0, 0.0, 0.0)], [(2.0, 0.0, 0.5)])
    runs = []
    for flat in (base, {**base, **zeros}):
        w = Wheel(WHEEL.from_flat(flat))
        w.set_command('torque', 0.05)
        runs.append([(o.speed_rad_s, *o.imbalance_force_body, *o.imbalance_torque_body,
                      *o.wrench_force_body, *o.wrench_torque_body) for o in samples(w, 3.0, 10)])
    assert runs[0] == runs[1]


def test_a_first_harmonic_of_u_s_is_the_static_imbalance() -> None:
    """h = 1, C = U_s, α = φ_s (and the same for U_d) equals the fundamental, instantaneous and
    averaged, with r × F included (wheel off the centre of mass)."""
    us, ud, phis, phid = 15e-6, 4e-6, 0.7, -0.4
    common = {'model': 'near_ideal', 'friction.coulomb': 0.002, 'wheel.initial_speed': 300.0,
              'wheel.axis': [0.0, 0.6, 0.8], 'wheel.position': [0.2, -0.1, 0.3]}
    a = Wheel(WHEEL.from_flat({**common, 'imbalance.static': us, 'imbalance.dynamic': ud,
                               'imbalance.static_phase': phis, 'imbalance.dynamic_phase': phid}))
    b = Wheel(WHEEL.from_flat({**common, **harmonics([(1.0, us, phis)], [(1.0, ud, phid)])}))
    for oa, ob in zip(samples(a, 2.0, 10), samples(b, 2.0, 10), strict=True):
        assert oa.speed_rad_s == ob.speed_rad_s
        for name in ('imbalance_force_body', 'imbalance_torque_body', 'wrench_force_body',
                     'wrench_torque_body'):
            x, y = getattr(oa, name), getattr(ob, name)
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-12 * np.abs(x).max())


def test_the_masterson_preset_shows_its_example_lines() -> None:
    """config/presets/masterson_harmonics.yaml: the §5 example coefficients, each line at
    h Ω/2π with C Ω² in the force and torque spectra (speed held by a torque equal to friction)."""
    flat = read_params_file(PRESETS / 'masterson_harmonics.yaml')
    config = WHEEL.from_flat({**flat, 'wheel.initial_speed': 100.0})
    w = Wheel(config)
    assert w.set_command('torque', config.friction.coulomb).accepted
    outs = samples(w, 8.0, 1)
    speed = np.array([o.speed_rad_s for o in outs])
    np.testing.assert_allclose(speed, 100.0, rtol=1e-12)
    e1, _ = radial_basis(np.array(config.wheel.axis))
    fx = np.array([o.imbalance_force_body for o in outs]) @ e1
    tx = np.array([o.imbalance_torque_body for o in outs]) @ e1
    h = config.imbalance.harmonics
    expected = {'force': ([1.01, 14.5, 10.67], [2.18e-7, 8.1e-9, 4.46e-9]),
                'torque': ([1.01, 14.49], [6.3e-9, 3.7e-10])}
    assert (list(h.force_numbers), list(h.force_coefficients)) == expected['force']
    assert (list(h.torque_numbers), list(h.torque_coefficients)) == expected['torque']
    for x, (numbers, coefs) in ((fx, expected['force']), (tx, expected['torque'])):
        spec = amplitude_spectrum(x, 1000.0, nperseg=8000)
        for hh, c in zip(numbers, coefs, strict=True):
            f = hh * 100.0 / (2 * math.pi)
            k = int(np.argmin(abs(spec.freq_hz - f)))
            assert spec.amplitude[k] == pytest.approx(c * 1e4, rel=0.01), (hh, f)


@pytest.mark.parametrize(('name', 'value', 'allowed'), [
    (f'{H}force_coefficients', [1e-6], '2 values, as many as imbalance.harmonics.force_numbers'),
    (f'{H}torque_phases', [0.0, 1.0, 2.0], '2 values'),
])
def test_unequal_lengths_are_refused_naming_the_parameter(name: str, value: list[float],
                                                          allowed: str) -> None:
    flat = harmonics([(2.0, 1e-6, 0.0), (3.0, 1e-6, 0.0)], [(2.0, 1e-7, 0.0), (3.0, 1e-7, 0.0)])
    WHEEL.from_flat(flat)
    with pytest.raises(ParameterError, match=f"'{name}'") as err:
        WHEEL.from_flat({**flat, name: value})
    assert allowed in str(err.value)
    with pytest.raises(ParameterError, match=f'{H}force_numbers'):
        WHEEL.from_flat({f'{H}force_numbers': [-1.0]})


# ------------------------------------------------------------------------ presets: one switch
NEAR_IDEAL_PRESETS = sorted(p for p in PRESETS.glob('*.yaml')
                            if read_params_file(p).get('model') == 'near_ideal')


def _held_spin(flat: dict[str, Any], speed: float) -> list[Output]:
    """A second at `speed`, held by a torque command equal to the Coulomb friction."""
    config = WHEEL.from_flat({**flat, 'wheel.initial_speed': speed})
    w = Wheel(config)
    w.set_command('torque', config.friction.coulomb)
    return samples(w, 1.0, 10)


@pytest.mark.parametrize('path', NEAR_IDEAL_PRESETS, ids=[p.stem for p in NEAR_IDEAL_PRESETS])
def test_a_near_ideal_preset_gets_its_jitter_with_one_parameter(path: Path) -> None:
    """Loaded as shipped, the preset's imbalance is switched off and exerts nothing; with the one
    parameter imbalance.enable true it acts: |F| = U_s Ω², |τ| = U_d Ω², the wrench non-zero."""
    flat = read_params_file(path)
    assert flat['imbalance.enable'] is False  # the file says so itself: nothing claimed idle
    speed = 0.5 * flat['wheel.max_speed']
    off = _held_spin(flat, speed)
    for o in off:
        for name in ('imbalance_force_body', 'imbalance_torque_body', 'wrench_force_body'):
            assert not getattr(o, name).any(), name
    on = _held_spin({**flat, 'imbalance.enable': True}, speed)
    for o in on:
        assert np.linalg.norm(o.imbalance_force_body) == pytest.approx(
            flat['imbalance.static'] * speed**2, rel=1e-9)
        assert np.linalg.norm(o.imbalance_torque_body) == pytest.approx(
            flat['imbalance.dynamic'] * speed**2, rel=1e-9)
        assert np.linalg.norm(o.wrench_force_body) > 0.0
    assert [o.speed_rad_s for o in on] == [o.speed_rad_s for o in off]  # no effect on the rotor


CONDITIONAL = {'motor.': lambda c: c.model == 'proposed',
               'speed_control.': lambda c: c.model == 'proposed',
               'thermal.': lambda c: c.thermal.enable}


@pytest.mark.parametrize('path', sorted(REPO.glob('config/**/*.yaml')),
                         ids=lambda p: p.name)
def test_no_shipped_wheel_file_gives_values_that_silently_do_nothing(path: Path) -> None:
    """A value a file gives acts under the file's own settings: motor and speed-loop values only
    under the proposed model, thermal values only with thermal.enable, imbalance values only
    when imbalance.enable is true or the file itself switches them off."""
    import yaml

    doc = yaml.safe_load(path.read_text(encoding='utf-8'))
    wheel_sections = [k for k in doc if k.rsplit('/', 1)[-1] in ('wheel_node', '**')]
    for section in wheel_sections:
        node = '/wheel_node' if section in ('/**', '/**/wheel_node') else section
        flat = read_params_file(path, node)
        config = WHEEL.from_flat(flat)
        for name, value in flat.items():
            for prefix, acts in CONDITIONAL.items():
                if name.startswith(prefix) and name != 'thermal.enable':
                    assert acts(config), (section, name, value)
        if not config.imbalance.enable:
            assert 'imbalance.enable' in flat, section
