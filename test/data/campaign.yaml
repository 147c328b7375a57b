# A fault campaign on the seed wheel (config/seed_2015.yaml), as in the README: speed loop at
# 100 rad/s, bearing degraded x3 from 120 s to 300 s, bus undervoltage from 400 s.
- {time: 0.0, command: speed, value: 100.0}
- {time: 120.0, fault: friction_factor, value: 3.0}
- {time: 300.0, fault: friction_factor, clear: true}
- {time: 400.0, fault: bus_voltage, value: 2.8}
