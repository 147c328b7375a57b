# Ithaco Type A reaction wheel, the current-mode model of B. Bialke (Ithaco), 1997/1998, as
# doc/model.md §7 gives it from secondary tables: K_t = K_e = 0.029, driver gain 0.19 A/V, limiter
# gain 95 V/(rad/s) × 0.19 A/V = 18.05 A·s/rad, overspeed limiter at ≈ 680 rad/s.
# Assumptions, labelled: 36 motor poles taken as N_r = N_c = 36; the 2 Ω input-filter resistance
# used as the winding R; I_max, V_bus and the viscous drag are not given (guesses below).
/**:
  ros__parameters:
    model: proposed
    wheel:
      inertia: 0.0077             # kg·m², Bialke
      max_speed: 0.0              # rad/s; none: the overspeed limiter bounds the speed
      max_torque: 0.0             # N·m; none: K_t·I_max bounds the torque
    friction:
      coulomb: 0.002              # N·m, Bialke
      viscous: 1.0e-6             # N·m·s/rad; guess (not given)
    motor:
      torque_constant: 0.029      # N·m/A, Bialke
      back_emf_constant: 0.029    # V·s/rad, Bialke
      resistance: 2.0             # Ω; assumption: the input-filter resistance
      max_current: 2.5            # A; guess (not given): ≈ 0.07 N·m
      bus_voltage: 28.0           # V; guess (not given): a 28 V bus
      speed_limit: 680.0          # rad/s, Bialke (≈ 6500 rpm)
      speed_limit_gain: 18.05     # A·s/rad, Bialke
      ripple_harmonic: 36.0       # per rev; assumption: 36 motor poles
      cogging_harmonic: 36.0      # per rev; assumption: 36 motor poles
