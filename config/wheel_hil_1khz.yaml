# rw_ros HIL profile: a 1 kHz wheel that sends at 1 kHz what flight software and spacecraft_node
# read every cycle (joint_states, momentum, reaction_torque, wrench) and the rest at what a
# human or an analysis reads (doc/interface.md, "Per-topic rates"). Layer it over a wheel file:
#   python -m rw_ros.nodes.wheel_node --ros-args --params-file config/wheel.yaml \
#       --params-file config/wheel_hil_1khz.yaml
# Every rate divides publish_rate: a topic at publish_rate / n goes in cycles 0, n, 2n, ... of
# the 1 kHz grid, with that cycle's stamp. /diagnostics stays once a second.
/**:
  ros__parameters:
    publish_rate: 1000.0          # Hz
    physics_rate: 1000.0          # Hz; 10000.0 answers a command one period sooner, at more CPU
    telemetry:
      status_rate: 10.0           # Hz: mode, current, power, limits, faults
      imbalance_rate: 10.0        # Hz: instantaneous imbalance force and torque, for analysis
      temperature_rate: 1.0       # Hz: the bearing temperature (time constant minutes)
      truth_rate: 10.0            # Hz: truth/joint_states, the exact state beside the measured
