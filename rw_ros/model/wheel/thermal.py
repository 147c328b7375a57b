"""Thermal drag (doc/model.md §3): a lumped bearing temperature and the viscous law b(T).

One heat capacity `C` (J/K) takes the heat of bearing friction and of the winding's I²R losses
and loses heat to ambient through one thermal resistance `R_th` (K/W):

    C dT/dt = P − (T − T_amb) / R_th        time constant τ = C R_th

For a power `P` held over a step of length h this is linear in T with the exact solution
`T(h) = T∞ + (T(0) − T∞) e^(−h/τ)`, `T∞ = T_amb + P R_th`; that is what `relax` evaluates (no
Euler step). The viscous coefficient follows `b(T) = b_ref exp(k_b (1/T − 1/T_ref))` with T in
kelvin. Temperatures here are degrees Celsius, as sensor_msgs/msg/Temperature carries them.
"""

from __future__ import annotations

import math

from rw_ros.model.wheel.parameters import ThermalParams

KELVIN_AT_0_C = 273.15
"""0 °C in kelvin."""


def viscous_factor(temperature_c: float, reference_c: float, activation_k: float) -> float:
    """b(T) / b_ref = exp(k_b (1/T − 1/T_ref)), dimensionless; temperatures °C, k_b in K."""
    t = temperature_c + KELVIN_AT_0_C
    t_ref = reference_c + KELVIN_AT_0_C
    return math.exp(activation_k * (1.0 / t - 1.0 / t_ref))


def relax(temperature_c: float, ambient_c: float, power_w: float, resistance_k_w: float,
          time_constant_s: float, dt_s: float) -> tuple[float, float]:
    """(T after dt_s in °C, heat lost to ambient over it in J) for a power held over dt_s.

    Exact for constant power: the heat lost is ∫ (T − T_amb)/R_th dt in closed form, so heat in
    = heat stored + heat lost holds to rounding over any run.
    """
    t_inf = ambient_c + power_w * resistance_k_w
    x = dt_s / time_constant_s
    decay = math.exp(-x)
    # 1 − e^(−x) without cancellation for the tiny x of a millisecond step and minutes of τ
    growth = -math.expm1(-x)
    t_end = t_inf + (temperature_c - t_inf) * decay
    lost = ((t_inf - ambient_c) * dt_s
            + (temperature_c - t_inf) * time_constant_s * growth) / resistance_k_w
    return t_end, lost


class BearingThermal:
    """The bearing's lumped temperature, stepped with the heat each physics step deposits."""

    def __init__(self, params: ThermalParams) -> None:
        self._p = params
        self.reset()

    def configure(self, params: ThermalParams) -> None:
        """Take new parameters between steps, keeping the temperature and the heat sums."""
        self._p = params
        self._update_factor()

    def reset(self) -> None:
        """Back to the initial temperature (or the reference one when off); sums to zero."""
        p = self._p
        self._t_c = p.initial_temperature_c if p.enable else p.reference_temperature_c
        self._t0_c = self._t_c
        self.heat_in_j = 0.0
        self.heat_lost_j = 0.0
        self._update_factor()

    @property
    def enabled(self) -> bool:
        """Whether the temperature evolves (`thermal.enable`)."""
        return self._p.enable

    @property
    def temperature_c(self) -> float:
        """Bearing temperature now, °C."""
        return self._t_c

    @property
    def factor(self) -> float:
        """b(T) / b_ref at the temperature now (1.0 when off)."""
        return self._factor

    @property
    def heat_stored_j(self) -> float:
        """C (T − T_start): heat stored since start or reset, J."""
        return self._p.heat_capacity * (self._t_c - self._t0_c)

    def step(self, heat_j: float, dt_s: float) -> None:
        """Deposit heat_j (J) uniformly over a step of dt_s (s) and advance the temperature."""
        p = self._p
        if not p.enable:
            return
        self._t_c, lost = relax(self._t_c, p.ambient_temperature_c, heat_j / dt_s,
                                p.thermal_resistance, p.time_constant_s, dt_s)
        self.heat_in_j += heat_j
        self.heat_lost_j += lost
        self._update_factor()

    def _update_factor(self) -> None:
        p = self._p
        self._factor = (viscous_factor(self._t_c, p.reference_temperature_c,
                                       p.viscous_activation) if p.enable else 1.0)
