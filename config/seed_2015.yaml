# The seed paper's test case: M. Fakhari Mehrjardi, H. Sanusi, M. A. Mohd Ali, "Developing a
# Proposed Satellite Reaction Wheel Model with Current Mode Control", IEEE IconSpace 2015,
# doi:10.1109/IconSpace.2015.7283839, §VI. The paper gives the flywheel inertia, Coulomb friction
# and the two imbalances (printed without units; the SI reading of doc/model.md §1 is used). Every
# other value is an assumption, labelled with where it comes from.
/**:
  ros__parameters:
    model: proposed
    publish_rate: 100.0           # Hz; assumption (a typical telemetry rate, doc/model.md §8)
    physics_rate: 1000.0          # Hz; assumption
    wheel:
      inertia: 0.031              # kg·m², seed §VI
      axis: [0.0, 0.0, 1.0]       # assumption: wheel spinning about body z
      position: [0.0, 0.0, 0.0]   # m; assumption: wheel at the centre of mass
      max_speed: 0.0              # rad/s; not given (the back-EMF limit bounds the speed)
      max_torque: 0.0             # N·m; not given (the current limit bounds the torque)
    friction:
      coulomb: 0.002              # N·m, seed §VI
      viscous: 0.0                # N·m·s/rad; not given, taken as zero
      static: 0.002               # N·m; not given, taken equal to Coulomb (no Stribeck hump)
      stribeck_speed: 0.1         # rad/s; unused while static = coulomb
    motor:
      torque_constant: 0.029      # N·m/A; assumption: Ithaco Type A (Bialke 1997)
      back_emf_constant: 0.029    # V·s/rad; assumption: Ithaco Type A (Bialke 1997)
      resistance: 2.0             # Ω; assumption: Ithaco's 2 Ω input filter as winding R
      max_current: 3.0            # A; assumption (≈ 0.087 N·m at K_t = 0.029)
      bus_voltage: 28.0           # V; assumption: a standard 28 V spacecraft bus
      driver_time_constant: 0.0   # s; assumption: current loop much faster than the wheel
      speed_limit: 0.0            # rad/s; the seed case runs without the overspeed limiter
      speed_limit_gain: 0.0       # A·s/rad
      ripple: 0.0                 # the seed case shows no ripple; off
      ripple_harmonic: 36.0       # per rev; assumption: Ithaco's 36 motor poles
      cogging: 0.0                # N·m; off
      cogging_harmonic: 36.0      # per rev; assumption: Ithaco's 36 motor poles
      torque_noise: 0.0           # N·m/√Hz; off
      quiescent_power: 0.0        # W; not given
      regenerative: false
    imbalance:
      static: 15.0e-6             # kg·m, seed §VI
      dynamic: 4.0e-6             # kg·m², seed §VI
      static_phase: 0.0           # rad; not given
      dynamic_phase: 0.0          # rad; not given
