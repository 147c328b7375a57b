# Blue Canyon Technologies RWP015, values from Basilisk's simIncludeRW.py (AVSLab). No motor data:
# near-ideal model with the wheel's torque and speed limits. The imbalances are guesses (labelled
# so in Basilisk too); they act once `imbalance.enable: true` is set (one parameter).
/**:
  ros__parameters:
    model: near_ideal
    wheel:
      inertia: 2.39e-5            # kg·m², Basilisk
      max_speed: 628.3185307179587  # rad/s = 6000 rpm, Basilisk
      max_torque: 0.004           # N·m, Basilisk
    friction:
      coulomb: 5.0e-5             # N·m, Basilisk
    imbalance:
      enable: false               # jitter off by default; true: these imbalances act
      static: 1.0e-7              # kg·m; guess (Basilisk)
      dynamic: 1.0e-8             # kg·m²; guess (Basilisk)
