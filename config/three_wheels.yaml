# Three reaction wheels on the body axes, one wheel_node each, from this one file:
#   wheel_node --ros-args -r __ns:=/rw1 --params-file config/three_wheels.yaml   (and /rw2, /rw3)
# The `/**` section holds what the wheels share (the default wheel of config/wheel.yaml: seed
# paper flywheel, Ithaco-style motor); each fully qualified section gives one wheel its axis and
# place. Sections merge in file order, so a wheel's own section wins. Units in trailing comments.
/**:
  ros__parameters:
    model: proposed
    publish_rate: 100.0           # Hz
    physics_rate: 1000.0          # Hz, an integer multiple of publish_rate
    frame_id: body
    command_timeout: 0.0          # s; 0.0 disables
    random_seed: 0                # each wheel draws its own stream from (seed, namespace)
    wheel:
      inertia: 0.031              # kg·m², seed §VI
      max_speed: 680.0            # rad/s; assumption, as config/wheel.yaml
    friction:
      coulomb: 0.002              # N·m, seed §VI
      viscous: 1.0e-6             # N·m·s/rad; assumption
      static: 0.003               # N·m; assumption: breakaway 1.5 × Coulomb
    motor:
      torque_constant: 0.029      # N·m/A, Ithaco Type A (Bialke)
      back_emf_constant: 0.029    # V·s/rad
      resistance: 2.0             # Ω; assumption
      max_current: 3.0            # A; assumption
      bus_voltage: 28.0           # V
      speed_limit: 680.0          # rad/s
      speed_limit_gain: 18.05     # A·s/rad
      quiescent_power: 3.0        # W; assumption
    imbalance:
      static: 15.0e-6             # kg·m, seed §VI
      dynamic: 4.0e-6             # kg·m², seed §VI
/rw1/wheel_node:
  ros__parameters:
    joint_name: rw1
    wheel:
      axis: [1.0, 0.0, 0.0]       # body x
      position: [0.1, 0.0, 0.0]   # m
/rw2/wheel_node:
  ros__parameters:
    joint_name: rw2
    wheel:
      axis: [0.0, 1.0, 0.0]       # body y
      position: [0.0, 0.1, 0.0]   # m
/rw3/wheel_node:
  ros__parameters:
    joint_name: rw3
    wheel:
      axis: [0.0, 0.0, 1.0]       # body z
      position: [0.0, 0.0, 0.1]   # m
