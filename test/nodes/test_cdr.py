"""wheel_node's telemetry bytes (rw_ros.nodes.cdr) against rclpy's own message conversion.

The node publishes each telemetry topic as serialized bytes; what a subscriber receives must be
the message `TelemetryMessages.build` makes (the one bags and `rw-ros simulate` carry), for
every value and every string length. Checked by rclpy's deserializer, in-process; the live
round trip between processes is every node test that reads telemetry.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import node_helpers  # noqa: F401 - message support imported with its warnings filtered
import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from rw_ros.interface.names import hardware_id, status_name
from rw_ros.model.wheel import Output, Wheel
from rw_ros.model.wheel.parameters import WheelConfig
from rw_ros.nodes import cdr
from rw_ros.nodes.conversions import TelemetryMessages


def _outputs() -> list[Output]:
    """Outputs of a wheel that runs, hits limits and has faults: varied numbers and strings."""
    wheel = Wheel(WheelConfig())
    outs = [wheel.initial_output()]
    rng = np.random.default_rng(12)
    for k in range(40):
        out = wheel.advance(1, [])
        values = {f.name: float(rng.normal() * 10.0 ** rng.integers(-12, 12))
                  for f in dataclasses.fields(out) if isinstance(getattr(out, f.name), float)}
        values.update({f.name: rng.normal(size=3) * 10.0 ** rng.integers(-9, 9)
                       for f in dataclasses.fields(out)
                       if isinstance(getattr(out, f.name), np.ndarray)})
        values['limits'] = ('current', 'emf', 'torque', 'speed')[:k % 5]
        values['faults'] = ('seized', 'bus_undervoltage')[:k % 3]
        values['command_clipped'] = bool(k % 2)
        values['rejected_commands'] = k * 977
        outs.append(dataclasses.replace(out, **values))
    return outs


NAMES = [('body', 'wheel', '/wheel_node', '/'), ('', '', '/a', '/a'),
         ('b', 'wh', '/rw12/wheel_node', '/rw12'), ('bod', 'whe', '/x/y/wheel_node', '/x/y'),
         ('b\u00e9dy', 'r\u00e4d', '/r\u00e4d/wheel_node', '/r\u00e4d')]


@pytest.mark.parametrize(('frame_id', 'joint', 'node', 'namespace'), NAMES)
def test_every_topic_decodes_to_the_built_message(frame_id: str, joint: str, node: str,
                                                  namespace: str) -> None:
    telemetry = TelemetryMessages(frame_id, joint, status_name(node), hardware_id(namespace))
    outs = _outputs()
    assert telemetry.use_encoders(outs[0]) == []
    for k, out in enumerate(outs):
        stamp = (k * 1_234_567_891_011) * (-1) ** k
        built = telemetry.build(out, stamp)
        live = telemetry.live(out, stamp)
        assert list(live) == list(built)
        for topic, data in live.items():
            assert isinstance(data, bytes), topic
            assert deserialize_message(data, type(built[topic])) == built[topic], (topic, k)


def test_before_the_check_live_gives_the_built_objects() -> None:
    telemetry = TelemetryMessages('body', 'wheel', 'n', 'h')
    out = Wheel(WheelConfig()).initial_output()
    assert telemetry.live(out, 5) == telemetry.build(out, 5)


def test_a_stamp_outside_the_time_message_is_refused_as_by_the_objects() -> None:
    telemetry = TelemetryMessages('body', 'wheel', 'n', 'h')
    out = Wheel(WheelConfig()).initial_output()
    telemetry.use_encoders(out)
    for stamp in (2**31 * 1_000_000_000, -(2**31) * 1_000_000_000 - 1):
        for make in (telemetry.build, telemetry.live):
            with pytest.raises(OverflowError):
                make(out, stamp)


def test_an_encoder_that_disagrees_is_not_used() -> None:
    """The check catches a field at the wrong place and a wrong value, not only a crash."""
    telemetry = TelemetryMessages('body', 'wheel', 'n', 'h')
    wire = cdr.TelemetryEncoder('body', 'wheel', 'n', 'h')

    def swapped(o: Output, sec: int, nsec: int) -> bytes:  # angle and speed exchanged
        return wire.joint_states(dataclasses.replace(
            o, measured_angle_rad=o.measured_speed_rad_s,
            measured_speed_rad_s=o.measured_angle_rad), sec, nsec)

    def off_by_ulp(o: Output, sec: int, nsec: int) -> bytes:
        v = o.momentum_body.copy()
        v[2] = math.nextafter(v[2], math.inf)
        return wire.momentum(dataclasses.replace(o, momentum_body=v), sec, nsec)

    def late(o: Output, sec: int, nsec: int) -> bytes:
        return wire.wrench(o, sec, nsec + 1)

    samples = [(o, 10**9 * k + 7, telemetry.build(o, 10**9 * k + 7))
               for k, o in enumerate(_outputs()[:5])]
    candidates = {'joint_states': swapped, 'momentum': off_by_ulp, 'wrench': late,
                  'reaction_torque': wire.reaction_torque}
    assert cdr.agreeing(candidates, samples) == {'reaction_torque'}


def test_a_topic_without_an_encoder_is_published_as_its_object() -> None:
    """How a new topic slots in: a builder alone; `live` sends its object beside the bytes."""
    from std_msgs.msg import Float64

    telemetry = TelemetryMessages('body', 'wheel', 'n', 'h')
    telemetry._builders['extra'] = lambda out, stamp: Float64(data=out.speed_rad_s)
    out = _outputs()[3]
    assert telemetry.use_encoders(out) == []
    live = telemetry.live(out, 10)
    assert live['extra'] == Float64(data=out.speed_rad_s)
    assert all(isinstance(live[t], bytes) for t in live if t != 'extra')


# ---------------------------------------------------------------------- reading
# The attitude controller reads the wheels' momentum and joint_states and the imu from their
# bytes (rw_ros.nodes.cdr.read_*): what it reads must be what rclpy's own deserializer gives.

def _random_messages(seed: int) -> list[tuple[Any, Any, Any]]:
    """(Vector3Stamped, JointState, Imu) with varied strings, sequence lengths and numbers."""
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import Imu, JointState

    rng = np.random.default_rng(seed)
    odd = [math.nan, math.inf, -math.inf, -0.0, 5e-324, 1.7976931348623157e308]
    out = []
    for k in range(60):
        def number() -> float:
            return float(rng.choice(odd)) if rng.random() < 0.2 else \
                float(rng.normal() * 10.0 ** rng.integers(-300, 300))
        frame = 'f' * int(rng.integers(0, 9)) + 'é' * (k % 2)
        v = Vector3Stamped()
        v.header.frame_id = frame
        v.header.stamp.sec = int(rng.integers(-2**31, 2**31))
        v.header.stamp.nanosec = int(rng.integers(0, 2**32))
        v.vector.x, v.vector.y, v.vector.z = number(), number(), number()
        j = JointState()
        j.header = v.header
        j.name = ['n' * int(rng.integers(0, 6)) for _ in range(int(rng.integers(0, 4)))]
        j.position = [number() for _ in range(int(rng.integers(0, 3)))]
        j.velocity = [number() for _ in range(int(rng.integers(0, 4)))]
        j.effort = [number() for _ in range(int(rng.integers(0, 3)))]
        imu = Imu()
        imu.header = v.header
        o, w = imu.orientation, imu.angular_velocity
        o.x, o.y, o.z, o.w = number(), number(), number(), number()
        w.x, w.y, w.z = number(), number(), number()
        imu.orientation_covariance = [number() for _ in range(9)]
        imu.linear_acceleration.x = number()
        out.append((v, j, imu))
    return out


def _same(a: Any, b: Any) -> bool:
    """Equal, NaN equal to NaN (and -0.0 told from 0.0)."""
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, float):
        return isinstance(b, float) and (math.isnan(a) and math.isnan(b) or
                                         (a == b and math.copysign(1, a) == math.copysign(1, b)))
    return a == b


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_the_readers_give_rclpys_values(seed: int) -> None:
    from rclpy.serialization import serialize_message

    from rw_ros.interface.telemetry import stamp_ns

    for v, j, imu in _random_messages(seed):
        got_v = cdr.read_vector3_stamped(serialize_message(v))
        assert _same(got_v, (stamp_ns(v), (v.vector.x, v.vector.y, v.vector.z))), (got_v, v)
        got_j = cdr.read_joint_velocity(serialize_message(j))
        assert _same(got_j, (stamp_ns(j), tuple(float(x) for x in j.velocity))), (got_j, j)
        o, w = imu.orientation, imu.angular_velocity
        got_i = cdr.read_imu(serialize_message(imu))
        assert _same(got_i, (stamp_ns(imu), (o.x, o.y, o.z, o.w), (w.x, w.y, w.z))), got_i
    assert cdr.readers_agree()


def test_bytes_not_plain_little_endian_cdr_are_left_to_rclpy() -> None:
    """Another encapsulation (big endian, XCDR2) gives None: the node deserializes those; bytes
    cut short raise, and the node deserializes those too (rclpy's error is then counted)."""
    import struct

    from rclpy.serialization import serialize_message

    from rw_ros.nodes.attitude_controller_node import joint_velocity

    v, j, imu = _random_messages(4)[0]
    for data in (serialize_message(v), serialize_message(j), serialize_message(imu)):
        for head in (b'\x00\x00', b'\x00\x07', b'\x00\x09'):
            other = head + data[2:]
            assert cdr.read_vector3_stamped(other) is None
            assert cdr.read_joint_velocity(other) is None
            assert cdr.read_imu(other) is None
    j.velocity, j.effort = [1.0, 2.0, 3.0], []  # the cut falls in the velocity
    data = serialize_message(j)
    with pytest.raises((struct.error, ValueError)):
        cdr.read_joint_velocity(data[:-9])
    assert joint_velocity(data) == (cdr.read_joint_velocity(data)[0], (1.0, 2.0, 3.0))

@functools.cache
def _rosbags_store() -> object:
    from rw_ros.files.bags import typestore

    return typestore()


def _plain_cdr(msg: object, type_name: str) -> bytes:
    """rclpy's serialization of `msg` with its alignment padding zeroed: rosbags' CDR writer
    over rosbags' reading of it. rclpy leaves padding bytes as they were in memory, so its
    bytes alone differ from run to run; those of an independent writer that zeroes them do not."""
    from rclpy.serialization import serialize_message

    store = _rosbags_store()
    return bytes(store.serialize_cdr(store.deserialize_cdr(serialize_message(msg), type_name),
                                     type_name))


@pytest.mark.parametrize('extra', [(), (('command_link', 'nsp'), ('nsp_frames_received', '7')),
                                   (('k\u00e9y', 'v\u00e4lue'), ('long', 'x' * 300))])
def test_every_topic_is_byte_for_byte_the_plain_serialization(extra: tuple) -> None:
    """The bytes the node sends are those of the message built the plain way and serialized by
    rclpy, padding zeroed, byte for byte: the ASCII shortcut of `status` and its general path
    (a non-ASCII or long value, a non-ASCII key), with and without extra status pairs."""
    from rclpy.serialization import serialize_message

    from rw_ros.interface.telemetry import WHEEL_TELEMETRY

    outs = _outputs()
    outs += [dataclasses.replace(outs[3], faults=('s\u00e9ized', 'x' * 130)),
             dataclasses.replace(outs[4], limits=('y' * 126,), faults=('z' * 127,))]
    for frame_id, joint, node, namespace in NAMES:
        telemetry = TelemetryMessages(frame_id, joint, status_name(node), hardware_id(namespace))
        telemetry.status_extra = lambda: extra
        assert telemetry.use_encoders(outs[0]) == []
        for k, out in enumerate(outs):
            stamp = (k * 1_234_567_891_011) * (-1) ** k
            built = telemetry.build(out, stamp)
            for topic, data in telemetry.live(out, stamp).items():
                assert len(data) == len(serialize_message(built[topic])), (topic, k)
                assert data == _plain_cdr(built[topic], WHEEL_TELEMETRY[topic]), (topic, k)
