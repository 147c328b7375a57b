# NanoAvionics RW0, values from Basilisk's simIncludeRW.py (AVSLab). No motor data: near-ideal
# model with the wheel's torque and speed limits. Friction and imbalances are guesses (labelled so
# in Basilisk too); the imbalances act once `imbalance.enable: true` is set (one parameter).
/**:
  ros__parameters:
    model: near_ideal
    wheel:
      inertia: 2.94e-5            # kg·m², Basilisk
      max_speed: 680.6784082777885  # rad/s = 6500 rpm, Basilisk
      max_torque: 0.0032          # N·m, Basilisk
    friction:
      coulomb: 5.0e-5             # N·m; guess (Basilisk)
    imbalance:
      enable: false               # jitter off by default; true: these imbalances act
      static: 1.0e-7              # kg·m; guess (Basilisk)
      dynamic: 1.0e-8             # kg·m²; guess (Basilisk)
