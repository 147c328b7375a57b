# rw_ros default wheel: the proposed model (current-mode drive, friction, disturbances) with the
# seed paper's flywheel (Fakhari Mehrjardi et al., IconSpace 2015) and Ithaco-style motor
# constants (Bialke 1997, via doc/model.md §7). Values the seed paper does not give are assumptions,
# marked "assumption" with their source. Units in trailing comments; every number is a double.
/**:
  ros__parameters:
    model: proposed
    publish_rate: 100.0           # Hz
    physics_rate: 1000.0          # Hz, an integer multiple of publish_rate
    frame_id: body
    joint_name: wheel
    command_timeout: 0.0          # s; 0.0 disables
    random_seed: 0
    wheel:
      inertia: 0.031              # kg·m², seed §VI
      axis: [0.0, 0.0, 1.0]       # body frame
      position: [0.0, 0.0, 0.0]   # m, body frame
      initial_speed: 0.0          # rad/s
      initial_angle: 0.0          # rad
      max_speed: 680.0            # rad/s (≈ 6500 rpm); assumption: above the Ithaco limiter
      max_torque: 0.0             # N·m; 0.0: limited by the current limit only
    friction:
      coulomb: 0.002              # N·m, seed §VI
      viscous: 1.0e-6             # N·m·s/rad; assumption (seed gives no value)
      static: 0.003               # N·m; assumption: breakaway 1.5 × Coulomb
      stribeck_speed: 0.1         # rad/s; assumption
    motor:
      torque_constant: 0.029      # N·m/A, Ithaco Type A (Bialke)
      back_emf_constant: 0.029    # V·s/rad, Ithaco Type A (Bialke)
      resistance: 2.0             # Ω; assumption: the 2 Ω input filter as winding resistance
      max_current: 3.0            # A; assumption (≈ 0.087 N·m)
      bus_voltage: 28.0           # V
      driver_time_constant: 0.0   # s; 0.0 = instantaneous
      speed_limit: 680.0          # rad/s, Ithaco overspeed limiter
      speed_limit_gain: 18.05     # A·s/rad = 95 V/(rad/s) × 0.19 A/V, Ithaco (Bialke)
      ripple: 0.0                 # fraction; off by default
      ripple_harmonic: 36.0       # per rev; assumption: the 36 motor poles
      cogging: 0.0                # N·m; off by default
      cogging_harmonic: 36.0      # per rev; assumption: the 36 motor poles
      torque_noise: 0.0           # N·m/√Hz; off by default
      quiescent_power: 3.0        # W; assumption
      regenerative: false
    imbalance:
      static: 15.0e-6             # kg·m, seed §VI
      dynamic: 4.0e-6             # kg·m², seed §VI
      static_phase: 0.0           # rad
      dynamic_phase: 0.0          # rad
    speed_control:
      kp: 12.0                    # A·s/rad
      ki: 42.0                    # A/rad
