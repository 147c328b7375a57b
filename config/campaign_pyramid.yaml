# A Monte Carlo campaign of the pyramid slew of closed_loop.yaml (90° about (1, 1, 1)/√3 at
# 2 °/s, then hold), with datasheet-level dispersions (issue 24):
#   rw-ros campaign config/campaign_pyramid.yaml --out out/campaign
#   rw-ros campaign report out/campaign
# Every value below is a 1σ, a range or a probability, each with its source or marked
# "assumption" (chosen here, typical of a small-satellite budget, not from a datasheet). The
# controller keeps the nominal values of closed_loop.yaml: it is what is qualified against the
# dispersed spacecraft and wheels. Format: doc/interface.md, "rw-ros campaign".
params_file: closed_loop.yaml
duration: 300.0                 # s: the slew (about 55 s) and 245 s of hold
seed: 20240924
runs: 100
settle_threshold: 0.01          # deg, as rw-ros loop reports settling
dispersions:
  # Mass properties: the principal moments ±3 % (1σ) and the products ±0.1 kg·m² (uniform);
  # assumption (a measured mass-properties budget; the controller keeps the nominal).
  - {node: /spacecraft_node, parameter: inertia, index: [0, 4, 8], distribution: normal,
     std: 0.03, apply: scale}
  - {node: /spacecraft_node, parameter: inertia, index: [1, 2, 5], symmetric: true,
     distribution: uniform, low: -0.1, high: 0.1, apply: add}
  # Initial conditions: a 2° (1σ per axis) attitude offset from the nominal start and a residual
  # rate of 1e-4 rad/s (1σ per axis) after the previous manoeuvre; assumption.
  - {node: /spacecraft_node, parameter: initial_attitude, distribution: rotation, std_deg: 2.0}
  - {node: /spacecraft_node, parameter: initial_rate, distribution: normal, std: 1.0e-4,
     apply: add}
  # Wheel axes: mounting misalignment, 0.1° (1σ per component of the rotation vector) per wheel;
  # assumption (a few mrad, a typical bracket tolerance).
  - {node: wheels, per_wheel: true, parameter: wheel.axis, distribution: rotation, std_deg: 0.1}
  # Rotor inertia ±1 % (1σ) per wheel; assumption (a datasheet tolerance).
  - {node: wheels, per_wheel: true, parameter: wheel.inertia, distribution: normal, std: 0.01,
     apply: scale}
  # Bearing friction per wheel: Coulomb ×(0.5 to 1.5), normal 1σ 20 % about the seed paper's
  # 0.002 N·m (§VI), truncated so it stays below the static 0.003 N·m; viscous ×0.5 to ×2
  # (uniform; lubricant temperature and ageing); assumption.
  - {node: wheels, per_wheel: true, parameter: friction.coulomb, distribution: truncated_normal,
     mean: 1.0, std: 0.2, low: 0.5, high: 1.5, apply: scale}
  - {node: wheels, per_wheel: true, parameter: friction.viscous, distribution: uniform,
     low: 0.5, high: 2.0, apply: scale}
  # Motor: K_t ±3 % (1σ) about the Ithaco Type A's 0.029 N·m/A (Bialke); assumption
  # (a typical winding tolerance).
  - {node: wheels, per_wheel: true, parameter: motor.torque_constant, distribution: normal,
     std: 0.03, apply: scale}
  # Imbalance: the seed paper's values (§VI) as the balancing specification's maxima, each wheel
  # somewhere below (uniform); assumption.
  - {node: wheels, per_wheel: true, parameter: imbalance.static, distribution: uniform,
     low: 0.0, high: 1.0, apply: scale}
  - {node: wheels, per_wheel: true, parameter: imbalance.dynamic, distribution: uniform,
     low: 0.0, high: 1.0, apply: scale}
  # Tachometer noise 0 to 0.01 rad/s (1σ), the same on every wheel; assumption. Every run draws
  # its own noise (the wheels' random_seed, in the table as rw1.random_seed, ...).
  - {node: wheels, parameter: sensor.speed_noise, distribution: uniform, low: 0.0, high: 0.01}
  # Failures on one wheel at a random time: a bearing degraded ×5 in 5 % of the runs, a seized
  # rotor in 2 % (the law has no failure detection: it keeps commanding all four); assumption.
  - {node: wheels, distribution: failure, fault: friction_factor, value: 5.0, probability: 0.05,
     time: [10.0, 290.0], name: bearing}
  - {node: wheels, distribution: failure, fault: seized, probability: 0.02,
     time: [10.0, 290.0], name: seizure}
