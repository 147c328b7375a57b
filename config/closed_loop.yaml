# The closed loop: a small satellite (about 10 kg·m² per axis) with four seed-paper wheels in a
# pyramid, spacecraft_node and attitude_controller_node, all from this one file:
#   rw-ros loop --params-file config/closed_loop.yaml --duration 300 --out loop.csv   (offline)
#   rw-ros launch --params-file config/closed_loop.yaml                               (live)
# The case: a 90° eigenaxis slew about the oblique body axis (1, 1, 1)/√3 at 2 °/s, then hold.
# Sections: `/**/wheel_node` is what every wheel shares, `/rwN/wheel_node` one wheel's own
# (sections merge in file order, so a wheel's own wins), then one section per other node.
# Units in trailing comments; "assumption" marks a value chosen here, not taken from a source.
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
      max_speed: 680.0            # rad/s (6500 rpm); assumption, as config/wheel.yaml
      max_torque: 0.08            # N·m; assumption, below K_t · max_current = 0.087
    friction:
      coulomb: 0.002              # N·m, seed paper §VI
      viscous: 1.0e-6             # N·m·s/rad; assumption
      static: 0.003               # N·m; assumption: breakaway 1.5 × Coulomb
    motor:
      torque_constant: 0.029      # N·m/A, Ithaco Type A (Bialke)
      back_emf_constant: 0.029    # V·s/rad, Ithaco Type A (Bialke)
      resistance: 2.0             # Ω; assumption (the Ithaco input-filter resistance)
      max_current: 3.0            # A; assumption
      bus_voltage: 28.0           # V; assumption (a common spacecraft bus)
      speed_limit: 680.0          # rad/s, overspeed limiter threshold
      speed_limit_gain: 18.05     # A·s/rad, Ithaco Type A (Bialke)
      quiescent_power: 3.0        # W; assumption
    imbalance:
      static: 15.0e-6             # kg·m, seed paper §VI
      dynamic: 4.0e-6             # kg·m², seed paper §VI
# A pyramid: each axis tilted β = 54.7356° (cos β = 1/√3) from body z, spread 90° apart about
# it, so each body axis sees the same torque and momentum capacity. The initial speeds
# (+50, −50, +50, −50 rad/s) lie in the null space of the axes: zero net momentum, and the
# wheels start away from zero speed, where stiction is worst. Positions: 0.2 m out, assumption.
/rw1/wheel_node:
  ros__parameters:
    joint_name: rw1
    wheel:
      axis: [0.816496580927726, 0.0, 0.5773502691896258]     # body frame, unit
      position: [0.2, 0.0, 0.0]                               # m
      initial_speed: 50.0                                     # rad/s
/rw2/wheel_node:
  ros__parameters:
    joint_name: rw2
    wheel:
      axis: [0.0, 0.816496580927726, 0.5773502691896258]
      position: [0.0, 0.2, 0.0]
      initial_speed: -50.0
/rw3/wheel_node:
  ros__parameters:
    joint_name: rw3
    wheel:
      axis: [-0.816496580927726, 0.0, 0.5773502691896258]
      position: [-0.2, 0.0, 0.0]
      initial_speed: 50.0
/rw4/wheel_node:
  ros__parameters:
    joint_name: rw4
    wheel:
      axis: [0.0, -0.816496580927726, 0.5773502691896258]
      position: [0.0, -0.2, 0.0]
      initial_speed: -50.0
/spacecraft_node:
  ros__parameters:
    # kg·m², row-major, about the centre of mass, wheels included: a small satellite of about
    # 10 kg·m² per axis with small products of inertia; assumption
    inertia: [10.0, 0.2, -0.1,
              0.2, 11.0, 0.1,
              -0.1, 0.1, 9.0]
    wheels: ['/rw1', '/rw2', '/rw3', '/rw4']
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
    wheels: ['/rw1', '/rw2', '/rw3', '/rw4']
    wheel_axes: [0.816496580927726, 0.0, 0.5773502691896258,    # as the wheels' wheel.axis
                 0.0, 0.816496580927726, 0.5773502691896258,
                 -0.816496580927726, 0.0, 0.5773502691896258,
                 0.0, -0.816496580927726, 0.5773502691896258]
    wheel_max_torque: [0.05, 0.05, 0.05, 0.05]  # N·m each; assumption, margin below 0.08
    wheel_inertias: [0.031, 0.031, 0.031, 0.031]  # kg·m², as the wheels' wheel.inertia
    wheel_max_speed: [680.0, 680.0, 680.0, 680.0]  # rad/s, as the wheels' wheel.max_speed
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
    max_slew_rate: 0.0349065850398866   # rad/s (2 °/s): body momentum J·ω ≈ 0.35 N·m·s
    max_slew_accel: 0.00174532925199433  # rad/s² (0.1 °/s²): 20 s to full rate
    command_mode: torque
    # The wheels follow the body (body_accel_topic /accel above), so the body answers the
    # motor torques with J − Σ I â âᵀ, not J: the law's feed-forward uses that (from
    # wheel_axes and wheel_inertias). Without it the slew overshoots its end by a few
    # hundredths of a degree and settles late (doc/closed_loop.md).
    coupled_wheels: true
    null_space:
      speed: 50.0                 # rad/s, keep |speed| near the initial 50 rad/s
      gain: 0.02                  # 1/s; assumption, slow against the attitude loop
