# The closed loop with three orthogonal wheels on the body axes (for tests and examples): the
# satellite of config/closed_loop.yaml, one seed-paper wheel per body axis, no null space.
#   rw-ros loop --params-file config/closed_loop_three_wheels.yaml --duration 300 --out l.csv
# The case: a 90° eigenaxis slew about (1, 1, 1)/√3 at 2 °/s, then hold. The wheels start at
# +30 rad/s each, a momentum bias of 0.93 N·m·s along (1, 1, 1) that keeps them away from zero
# speed (stiction) through the slew. Units in trailing comments; "assumption" marks a value
# chosen here, not taken from a source.
/**/wheel_node:
  ros__parameters:
    model: proposed
    publish_rate: 100.0           # Hz, the spacecraft integrates at this period
    physics_rate: 1000.0          # Hz, an integer multiple of publish_rate
    frame_id: body
    command_timeout: 1.0          # s; idle if the controller (10 Hz) falls silent; assumption
    random_seed: 0                # each wheel draws its own stream from (seed, namespace)
    # Body coupling, as real wheels are: each wheel integrates I (Ω̇ + â·ω̇) = τ_m − τ_f with
    # the spacecraft's angular acceleration ω̇ (its `accel`, live and in rw-ros loop), not
    # on a fixed base, which would miss I/J ≈ 0.3 % of the body's rate change. The
    # controller then needs coupled_wheels: true (below).
    body_accel_topic: /accel
    wheel:
      inertia: 0.031              # kg·m², seed paper §VI
      max_speed: 680.0            # rad/s; assumption, as config/wheel.yaml
      max_torque: 0.08            # N·m; assumption, below K_t · max_current = 0.087
      initial_speed: 30.0         # rad/s; assumption (momentum bias, see above)
    friction:
      coulomb: 0.002              # N·m, seed paper §VI
      viscous: 1.0e-6             # N·m·s/rad; assumption
      static: 0.003               # N·m; assumption: breakaway 1.5 × Coulomb
    motor:
      torque_constant: 0.029      # N·m/A, Ithaco Type A (Bialke)
      back_emf_constant: 0.029    # V·s/rad, Ithaco Type A (Bialke)
      resistance: 2.0             # Ω; assumption
      max_current: 3.0            # A; assumption
      bus_voltage: 28.0           # V; assumption
      speed_limit: 680.0          # rad/s, overspeed limiter threshold
      speed_limit_gain: 18.05     # A·s/rad, Ithaco Type A (Bialke)
      quiescent_power: 3.0        # W; assumption
    imbalance:
      static: 15.0e-6             # kg·m, seed paper §VI
      dynamic: 4.0e-6             # kg·m², seed paper §VI
/rw1/wheel_node:
  ros__parameters:
    joint_name: rw1
    wheel:
      axis: [1.0, 0.0, 0.0]       # body x
      position: [0.2, 0.0, 0.0]   # m; assumption
/rw2/wheel_node:
  ros__parameters:
    joint_name: rw2
    wheel:
      axis: [0.0, 1.0, 0.0]       # body y
      position: [0.0, 0.2, 0.0]   # m; assumption
/rw3/wheel_node:
  ros__parameters:
    joint_name: rw3
    wheel:
      axis: [0.0, 0.0, 1.0]       # body z
      position: [0.0, 0.0, 0.2]   # m; assumption
/spacecraft_node:
  ros__parameters:
    # kg·m², row-major, about the centre of mass, wheels included; assumption, as
    # config/closed_loop.yaml
    inertia: [10.0, 0.2, -0.1,
              0.2, 11.0, 0.1,
              -0.1, 0.1, 9.0]
    wheels: ['/rw1', '/rw2', '/rw3']
    initial_attitude: [0.0, 0.0, 0.0, 1.0]     # x y z w: body aligned with inertial
    initial_rate: [0.0, 0.0, 0.0]              # rad/s, body frame
    publish_rate: 100.0                        # Hz, imu and angular_momentum
    wheel_timeout: 0.5                         # s, contract default
    # The live loop runs on this node's paced /clock (rw-ros launch then puts every node on
    # use_sim_time): one period at a time, each once every wheel and the controller answered it,
    # at most clock.speed model seconds per wall second. A busy machine slows the pace (a WARN
    # says so) instead of losing periods. clock.publish: false is the wall-clock loop, an
    # explicit choice: each node on its own timer, a late message applied late.
    clock:
      publish: true
      speed: 1.0                               # model s per wall s: real time; 0.0 as fast as
                                               # the nodes answer
/attitude_controller_node:
  ros__parameters:
    wheels: ['/rw1', '/rw2', '/rw3']
    wheel_axes: [1.0, 0.0, 0.0,                # as the wheels' wheel.axis
                 0.0, 1.0, 0.0,
                 0.0, 0.0, 1.0]
    wheel_max_torque: [0.05, 0.05, 0.05]       # N·m each; assumption, margin below 0.08
    wheel_inertias: [0.031, 0.031, 0.031]      # kg·m², as the wheels' wheel.inertia
    wheel_max_speed: [680.0, 680.0, 680.0]     # rad/s, as the wheels' wheel.max_speed
    inertia: [10.0, 0.2, -0.1, 0.2, 11.0, 0.1, -0.1, 0.1, 9.0]  # kg·m², as spacecraft_node
    gains:
      k: 0.4                      # N·m: natural frequency sqrt(K/4J) = 0.1 rad/s at J = 10
      p: 2.0                      # N·m·s: damping P/sqrt(K J) = 1.0 (critical) at J = 10
      ki: 0.01                    # 1/s: integral on; slowest pole then 0.026 1/s
      integral_limit: 2.0         # s, bound on each component of ∫σ dt; assumption
    control_rate: 10.0            # Hz
    # x y z w: 90° about (1, 1, 1)/√3, q = (sin 45° · axis, cos 45°)
    target_attitude: [0.408248290463863, 0.408248290463863, 0.408248290463863,
                      0.7071067811865476]
    max_slew_rate: 0.0349065850398866    # rad/s (2 °/s)
    max_slew_accel: 0.00174532925199433  # rad/s² (0.1 °/s²): 20 s to full rate
    command_mode: torque
    # The wheels follow the body (body_accel_topic /accel above), so the body answers the
    # motor torques with J − Σ I â âᵀ, not J: the law's feed-forward uses that (from
    # wheel_axes and wheel_inertias). Without it the slew overshoots its end by a few
    # hundredths of a degree and settles late (doc/closed_loop.md).
    coupled_wheels: true
