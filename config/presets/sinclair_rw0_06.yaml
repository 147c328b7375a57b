# Sinclair Interplanetary RW-0.06, from its datasheet: 0.06 N·m·s nominal momentum, 0.020 N·m
# torque, static imbalance 0.25 g·mm, dynamic imbalance 2.5 g·mm². No motor data: near-ideal model.
# The datasheet gives no speed or inertia: the 6000 rpm top speed is an assumption, and the
# inertia is derived from it as I = H / ω_max (assumption). The friction is a guess. The
# imbalances act once `imbalance.enable: true` is set (one parameter).
/**:
  ros__parameters:
    model: near_ideal
    wheel:
      inertia: 9.549296585513721e-5  # kg·m² = 0.06 N·m·s / 628.32 rad/s; derived from assumption
      max_speed: 628.3185307179587  # rad/s = 6000 rpm; assumption
      max_torque: 0.02            # N·m, datasheet
    friction:
      coulomb: 1.0e-4             # N·m; guess
    imbalance:
      enable: false               # jitter off by default; true: these imbalances act
      static: 2.5e-7              # kg·m = 0.25 g·mm, datasheet
      dynamic: 2.5e-9             # kg·m² = 2.5 g·mm², datasheet
