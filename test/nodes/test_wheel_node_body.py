"""wheel_node follows the body's angular acceleration on `body_accel_topic`; warns of sampling."""

from __future__ import annotations

from pathlib import Path

from geometry_msgs.msg import AccelStamped
from node_helpers import Probe, WheelProcess, stamp_ns, wait_for, write_params
from sensor_msgs.msg import JointState


def test_body_acceleration_topic_drives_the_relative_speed(tmp_path: Path) -> None:
    """A held α about the axis, no friction, idle: the relative speed falls at exactly α."""
    alpha = 2.0
    path = write_params(tmp_path, 'body.yaml', {
        'model': 'proposed', 'wheel.inertia': 0.031, 'motor.ripple': 0.01,
        'body_accel_topic': '/t_body/accel'})
    probe = Probe('test_body_accel_probe')
    try:
        joints = probe.collect('/t_body/joint_states', JointState)
        with WheelProcess(['--params-file', str(path), '-r', '__ns:=/t_body'],
                          tmp_path / 'node.log') as proc:
            # ripple at 36/rev up to V/K_e at 1 kHz is under-sampled: warned at start
            assert wait_for(lambda: 'under-samples motor.ripple' in proc.output()), proc.output()
            assert wait_for(lambda: len(joints.snapshot()) > 5), proc.output()
            pub = probe.publisher('/t_body/accel', AccelStamped)
            assert wait_for(lambda: pub.get_subscription_count() > 0), proc.output()
            msg = AccelStamped()
            msg.accel.angular.z = alpha

            def moving() -> bool:
                pub.publish(msg)
                last = joints.last()
                return last is not None and last.velocity[0] < -0.1
            assert wait_for(moving), proc.output()
            seen = len(joints.snapshot())
            assert wait_for(lambda: len(joints.snapshot()) > seen + 20), proc.output()
            tail = joints.snapshot()[seen:]
            for a, b in zip(tail, tail[1:], strict=False):
                rate = (b.velocity[0] - a.velocity[0]) / ((stamp_ns(b) - stamp_ns(a)) * 1e-9)
                assert abs(rate + alpha) < 1e-9 * alpha, rate
    finally:
        probe.close()
