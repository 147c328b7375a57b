# Harmonic imbalance jitter after R. A. Masterson and D. W. Miller (MIT), J. Sound Vib. 2002: the
# example coefficients of doc/model.md §5, "measured on a small wheel", as imbalance.harmonics.
# That wheel's other data are not given there: the rest is the seed wheel of seed_2015.yaml
# (inertia and Coulomb friction of the seed paper; K_t = K_e = 0.029 and the 2 Ω winding of the
# Ithaco Type A, Bialke 1997, an assumption), so this file is an example of the harmonic terms,
# not a model of a particular wheel. The fundamental is the h = 1.01 terms (imbalance.static and
# .dynamic are zero). Each term adds C ω² û(h θ + α); phases are not given: assumption 0.0.
/**:
  ros__parameters:
    model: proposed
    wheel:
      inertia: 0.031              # kg·m², seed paper §VI (assumption: the wheel under the terms)
    friction:
      coulomb: 0.002              # N·m, seed paper §VI
    motor:
      torque_constant: 0.029      # N·m/A; assumption: Ithaco Type A (Bialke 1997)
      back_emf_constant: 0.029    # V·s/rad; assumption: Ithaco Type A (Bialke 1997)
      resistance: 2.0             # Ω; assumption: Ithaco's 2 Ω input filter as winding R
      max_current: 3.0            # A; assumption (≈ 0.087 N·m), as seed_2015.yaml
      bus_voltage: 28.0           # V; assumption: a 28 V bus
    imbalance:
      enable: true                # the point of this file: the harmonic terms act
      static: 0.0                 # kg·m; carried by the h = 1.01 force term
      dynamic: 0.0                # kg·m²; carried by the h = 1.01 torque term
      harmonics:
        force_numbers: [1.01, 14.5, 10.67]              # per rev, Masterson (doc/model.md §5)
        force_coefficients: [2.18e-7, 8.1e-9, 4.46e-9]  # N/(rad/s)² = kg·m, Masterson
        force_phases: [0.0, 0.0, 0.0]                   # rad; not given: assumption
        torque_numbers: [1.01, 14.49]                   # per rev, Masterson
        torque_coefficients: [6.3e-9, 3.7e-10]          # N·m/(rad/s)² = kg·m², Masterson
        torque_phases: [0.0, 0.0]                       # rad; not given: assumption
