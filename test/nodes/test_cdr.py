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
