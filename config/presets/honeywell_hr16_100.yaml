# Honeywell HR16-100 (100 N·m·s class), values from Basilisk's simIncludeRW.py (AVSLab), which
# derives the inertia as I = H / ω_max. No motor data: near-ideal model with the wheel's torque
# and speed limits. The imbalances are the wheel's; they act once `imbalance.enable: true` is
# set (one parameter).
/**:
  ros__parameters:
    model: near_ideal
    wheel:
      inertia: 0.159              # kg·m², Basilisk (I = H/ω_max)
      max_speed: 628.3185307179587  # rad/s = 6000 rpm, Basilisk
      max_torque: 0.2             # N·m, Basilisk
    friction:
      coulomb: 0.0005             # N·m, Basilisk
    imbalance:
      enable: false               # jitter off by default; true: these imbalances act
      static: 4.8e-6              # kg·m, Basilisk
      dynamic: 15.4e-7            # kg·m², Basilisk
