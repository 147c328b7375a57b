"""wheel_node's telemetry as serialized CDR bytes, written in place at fixed offsets.

`rclpy.Publisher.publish` sends a `bytes` message as it is (the public serialized path), which
skips building a message object and rclpy's conversion of it: about 15 µs of the 30 µs a
publish of an object costs (benchmarks/CPU_PROFILE.md). The encoding is plain CDR, little
endian (XCDR1, encapsulation 0x0001), the one the ROS 2 middlewares use for these types; no
library writes it from Python without building the message object first, so it is written
here, for the four message types of the wheel's telemetry only. Each encoder is checked against
rclpy's own serialization (`agreeing`) before a node uses it, so a middleware that encodes
otherwise gets message objects, not wrong bytes.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

ENCAPSULATION = b'\x00\x01\x00\x00'
"""Plain CDR, little endian: the first four bytes of every message."""

_STAMP = struct.Struct('<iI')  # builtin_interfaces/Time, right after the encapsulation
_U32 = struct.Struct('<I')
_F64 = struct.Struct('<d')
_F64X2 = struct.Struct('<2d')
_F64X3 = struct.Struct('<3d')
_F64X6 = struct.Struct('<6d')


class _Layout:
    """A message's bytes laid out once: constants written, variable fields zero, offsets kept."""

    def __init__(self, frame_id: str) -> None:
        self.buf = bytearray(ENCAPSULATION)
        self.buf += _STAMP.pack(0, 0)  # header.stamp at offset 4
        self.string(frame_id)  # header.frame_id

    def align(self, n: int) -> None:
        """Pad to a multiple of n bytes from the start of the payload (after encapsulation)."""
        self.buf += b'\0' * (-(len(self.buf) - len(ENCAPSULATION)) % n)

    def u32(self, value: int) -> None:
        """A uint32 (also a sequence's length)."""
        self.align(4)
        self.buf += _U32.pack(value)

    def string(self, text: str) -> None:
        """A string: its UTF-8 length with the terminating NUL, the bytes, the NUL."""
        raw = text.encode()
        self.u32(len(raw) + 1)
        self.buf += raw + b'\0'

    def doubles(self, n: int) -> int:
        """n float64 (zero); their offset."""
        self.align(8)
        offset = len(self.buf)
        self.buf += bytes(8 * n)
        return offset


class TelemetryEncoder:
    """The wheel's telemetry messages as CDR bytes, from (output, stamp sec, stamp nanosec).

    `out` is a `rw_ros.model.wheel.Output` (any object with its field names); the fields each
    message carries are those of `rw_ros.nodes.conversions.TelemetryMessages`.
    """

    def __init__(self, frame_id: str, joint_name: str, status_name: str,
                 hardware_id: str) -> None:
        joint = _Layout(frame_id)
        joint.u32(1)
        joint.string(joint_name)
        offsets = []
        for _ in range(3):  # position, velocity, effort: one value each
            joint.u32(1)
            offsets.append(joint.doubles(1))
        self._joint, self._joint_offsets = joint.buf, tuple(offsets)
        self._truth = bytearray(joint.buf)
        vector = _Layout(frame_id)
        self._vector_at = vector.doubles(3)
        self._momentum, self._reaction = vector.buf, bytearray(vector.buf)
        wrench = _Layout(frame_id)
        self._wrench_at = wrench.doubles(6)
        self._imbalance, self._wrench = wrench.buf, bytearray(wrench.buf)
        temperature = _Layout(frame_id)
        self._temperature_at = temperature.doubles(2)  # temperature, variance
        self._temperature = temperature.buf
        status = _Layout(frame_id)
        status.u32(1)  # one DiagnosticStatus
        self._status_frame = bytes(status.buf[4 + _STAMP.size:])  # after the stamp
        self._status_name = b'\0' * (-(len(status.buf) + 1) % 4) + _chunk(status_name.encode())
        self._hardware_id = _chunk(hardware_id.encode())
        self._keys: dict[str, tuple[bytes, str]] = {}  # status key -> its chunk (`_key`)

    def joint_states(self, out: Any, sec: int, nsec: int) -> bytes:
        """sensor_msgs/JointState: the measured angle and speed, the motor torque."""
        return self._joints(self._joint, sec, nsec, out.measured_angle_rad,
                            out.measured_speed_rad_s, out.motor_torque_nm)

    def truth_joint_states(self, out: Any, sec: int, nsec: int) -> bytes:
        """sensor_msgs/JointState: the exact angle and speed, the motor torque."""
        return self._joints(self._truth, sec, nsec, out.angle_rad, out.speed_rad_s,
                            out.motor_torque_nm)

    def _joints(self, buf: bytearray, sec: int, nsec: int, position: float, velocity: float,
                effort: float) -> bytes:
        at_position, at_velocity, at_effort = self._joint_offsets
        _STAMP.pack_into(buf, 4, sec, nsec)
        _F64.pack_into(buf, at_position, position)
        _F64.pack_into(buf, at_velocity, velocity)
        _F64.pack_into(buf, at_effort, effort)
        return bytes(buf)

    def momentum(self, out: Any, sec: int, nsec: int) -> bytes:
        """geometry_msgs/Vector3Stamped: the wheel's angular momentum, body frame."""
        return self._vector(self._momentum, sec, nsec, out.momentum_body)

    def reaction_torque(self, out: Any, sec: int, nsec: int) -> bytes:
        """geometry_msgs/Vector3Stamped: the reaction torque, body frame."""
        return self._vector(self._reaction, sec, nsec, out.reaction_torque_body)

    def _vector(self, buf: bytearray, sec: int, nsec: int, v: Any) -> bytes:
        _STAMP.pack_into(buf, 4, sec, nsec)
        _F64X3.pack_into(buf, self._vector_at, *v.tolist())
        return bytes(buf)

    def imbalance(self, out: Any, sec: int, nsec: int) -> bytes:
        """geometry_msgs/WrenchStamped: the imbalance force and torque, body frame."""
        return self._wrench6(self._imbalance, sec, nsec, out.imbalance_force_body,
                             out.imbalance_torque_body)

    def wrench(self, out: Any, sec: int, nsec: int) -> bytes:
        """geometry_msgs/WrenchStamped: the averaged wrench on the body, body frame."""
        return self._wrench6(self._wrench, sec, nsec, out.wrench_force_body,
                             out.wrench_torque_body)

    def temperature(self, out: Any, sec: int, nsec: int) -> bytes:
        """sensor_msgs/Temperature: the bearing temperature, °C, variance 0."""
        buf = self._temperature
        _STAMP.pack_into(buf, 4, sec, nsec)
        _F64X2.pack_into(buf, self._temperature_at, float(out.temperature_c), 0.0)
        return bytes(buf)

    def _wrench6(self, buf: bytearray, sec: int, nsec: int, force: Any, torque: Any) -> bytes:
        _STAMP.pack_into(buf, 4, sec, nsec)
        _F64X6.pack_into(buf, self._wrench_at, *force.tolist(), *torque.tolist())
        return bytes(buf)

    def status(self, sec: int, nsec: int, level: bytes, message: str,
               values: Sequence[tuple[str, str]]) -> bytes:
        """diagnostic_msgs/DiagnosticArray of one DiagnosticStatus (name and hardware_id
        fixed) with `level`, `message` and the key/value pairs."""
        return self.status_encoder(())(sec, nsec, level, message, (), values)

    def status_encoder(self, keys: Sequence[str]) -> StatusEncoder:
        """The `status` encoder of values whose first keys are always `keys`: it takes their
        texts in that order, then any more (key, value) pairs, and gives what `status` gives."""
        fixed = [self._key(k) for k in keys]
        fixed_text = [text for _, text in fixed]
        frame, name, hardware = self._status_frame, self._status_name, self._hardware_id
        heads: dict[tuple[bytes, str], bytes] = {}  # (level, message) -> from frame to values

        def encode(sec: int, nsec: int, level: bytes, message: str, texts: Sequence[str],
                   pairs: Sequence[tuple[str, str]] = ()) -> bytes:
            head = heads.get((level, message))
            if head is None:
                if len(heads) >= _HEADS_KEPT:  # a status has few messages; never a leak
                    heads.clear()
                head = heads[level, message] = (frame + level + name
                                                + _chunk(message.encode()) + hardware)
            more = [(self._key(k), v) for k, v in pairs] if pairs else ()
            try:
                values = _ascii_values(fixed_text, texts, more)
            except (UnicodeEncodeError, IndexError):  # a text not ASCII, or 127 bytes long
                values = _values([*zip(fixed, texts, strict=True), *more])
            return b''.join((ENCAPSULATION, _STAMP.pack(sec, nsec), head,
                             _U32.pack(len(texts) + len(more)), values))
        return encode

    def _key(self, key: str) -> tuple[bytes, str]:
        """A status key's string chunk, as bytes and as latin-1 text (made once a key)."""
        k = self._keys.get(key)
        if k is None:
            raw = _chunk(key.encode())
            k = self._keys[key] = (raw, raw.decode('latin-1'))
        return k


StatusEncoder = Callable[..., bytes]
"""`TelemetryEncoder.status_encoder`'s function: (sec, nsec, level, message, texts, pairs)."""

_HEADS_KEPT = 64
"""Most (level, message) heads a status encoder keeps before it starts afresh."""

Keyed = Sequence[tuple[tuple[bytes, str], str]]
"""Status values with their key chunks (`TelemetryEncoder._key`)."""


def _values(keyed: Keyed) -> bytes:
    """The key/value pairs of a status as CDR: each an aligned key chunk and a value string,
    padded to 4 bytes but for the last (the padding after the last string is not the
    message's)."""
    parts = []
    for (key, _), value in keyed:
        raw = value.encode()
        parts += (key, _U32.pack(len(raw) + 1), raw, _TAIL[len(raw) & 3])
    if parts:
        parts[-1] = b'\0'
    return b''.join(parts)


def _ascii_values(keys: Sequence[str], texts: Sequence[str], more: Keyed) -> bytes:
    """`_values` of `keys` (chunks as text) with `texts`, then `more`, when every key and value
    is ASCII and shorter than 127 bytes (else UnicodeEncodeError or IndexError): joined as text
    and encoded once, every length prefix then ASCII too. Half the time of encoding and packing
    each value, a dozen a cycle."""
    pieces = []
    for key, value in zip(keys, texts, strict=True):
        pieces += (key, _LENGTH_TEXT[len(value)], value, _TAIL_TEXT[len(value) & 3])
    for (_, key), value in more:
        pieces += (key, _LENGTH_TEXT[len(value)], value, _TAIL_TEXT[len(value) & 3])
    if pieces:
        pieces[-1] = '\0'
    return ''.join(pieces).encode('ascii')


def _chunk(raw: bytes) -> bytes:
    """A CDR string that starts aligned: length with the NUL, bytes, NUL, padding to 4."""
    return _U32.pack(len(raw) + 1) + raw + _TAIL[len(raw) & 3]


_TAIL = (b'\0\0\0\0', b'\0\0\0', b'\0\0', b'\0')  # NUL and padding, by length modulo 4
_TAIL_TEXT = tuple(t.decode() for t in _TAIL)
_LENGTH_TEXT = tuple(_U32.pack(n + 1).decode('latin-1') for n in range(127))
"""The length prefix of an n-byte string, n < 127, as ASCII text."""


def agreeing(encoders: Mapping[str, Callable[[Any, int, int], bytes]],
             samples: Iterable[tuple[Any, int, Mapping[str, Any]]]) -> set[str]:
    """The topics whose encoder gives, for every (output, stamp ns, messages) sample, bytes that
    rclpy deserializes to the sample's message and that begin as rclpy's own serialization."""
    from rclpy.serialization import deserialize_message, serialize_message

    agreed = set(encoders)
    for out, stamp_ns, messages in samples:
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        for topic in list(agreed):
            msg = messages.get(topic)
            try:
                data = encoders[topic](out, sec, nsec)
                same = (msg is not None
                        and data[:4] == serialize_message(msg)[:4]
                        and deserialize_message(data, type(msg)) == msg)
            except Exception:  # noqa: BLE001 - whatever the encoder or rclpy raise: not used
                same = False
            if not same:
                agreed.discard(topic)
    return agreed


# ---------------------------------------------------------------------- reading
# The attitude controller reads about 900 messages a second (four wheels' momentum and
# joint_states, the imu) for a handful of numbers each; rclpy's conversion into message
# objects cost 12-36 µs a message (JointState, Imu), the whole of it Python objects the
# controller drops at once. These read the numbers from the bytes taken raw, in plain CDR little
# endian only (anything else: None, and the caller deserializes as rclpy does), and
# `readers_agree` checks them against rclpy's own serialization before a node uses them.

_F64X4 = struct.Struct('<4d')


def _after_header(data: bytes) -> tuple[int, int] | None:
    """(stamp ns, offset after header.frame_id) of a plain little-endian CDR message whose
    first field is a std_msgs/Header; None for another encoding."""
    if data[:2] != ENCAPSULATION[:2]:
        return None
    sec, nsec = _STAMP.unpack_from(data, 4)
    (n,) = _U32.unpack_from(data, 12)
    return sec * 1_000_000_000 + nsec, 16 + n


def _aligned(offset: int, n: int) -> int:
    """`offset` (from the start of the bytes) padded to a multiple of n from the payload's."""
    return offset + (-(offset - len(ENCAPSULATION)) % n)


def _doubles(data: bytes, offset: int) -> tuple[tuple[float, ...], int]:
    """A sequence<float64> at `offset`: its values and the offset after it."""
    offset = _aligned(offset, 4)
    (n,) = _U32.unpack_from(data, offset)
    start = _aligned(offset + 4, 8) if n else offset + 4
    if start + 8 * n > len(data):
        raise ValueError(f'a sequence of {n} float64 past the end of {len(data)} bytes')
    return struct.unpack_from(f'<{n}d', data, start), start + 8 * n


def read_vector3_stamped(data: bytes) -> tuple[int, tuple[float, float, float]] | None:
    """geometry_msgs/Vector3Stamped: (stamp ns, (x, y, z)); None if not plain CDR."""
    header = _after_header(data)
    if header is None:
        return None
    return header[0], _F64X3.unpack_from(data, _aligned(header[1], 8))


def read_joint_velocity(data: bytes) -> tuple[int, tuple[float, ...]] | None:
    """sensor_msgs/JointState: (stamp ns, velocity); None if not plain CDR."""
    header = _after_header(data)
    if header is None:
        return None
    offset = _aligned(header[1], 4)
    (names,) = _U32.unpack_from(data, offset)
    offset += 4
    for _ in range(names):
        offset = _aligned(offset, 4)
        (n,) = _U32.unpack_from(data, offset)
        offset += 4 + n
    _, offset = _doubles(data, offset)  # position
    return header[0], _doubles(data, offset)[0]


def read_imu(data: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...]] | None:
    """sensor_msgs/Imu: (stamp ns, orientation x y z w, angular_velocity); None if not plain
    CDR."""
    header = _after_header(data)
    if header is None:
        return None
    at = _aligned(header[1], 8)
    # orientation, its covariance (9), then angular_velocity
    return header[0], _F64X4.unpack_from(data, at), _F64X3.unpack_from(data, at + 8 * 13)


def readers_agree() -> bool:
    """Whether the readers above give rclpy's values for its own serialization of sample
    messages (frame ids and joint names of every length modulo 4, empty sequences)."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState

    for k, frame in enumerate(('', 'b', 'bo', 'bod', 'body', 'body_frame')):
        v = Vector3Stamped()
        v.header.frame_id = frame
        v.header.stamp.sec, v.header.stamp.nanosec = k - 2, 123_456_789 + k
        v.vector.x, v.vector.y, v.vector.z = 1.5 * k, -2.0, 1e-300
        j = JointState()
        j.header = v.header
        j.name = [frame * n for n in range(k % 3)]
        j.position = [0.25] * (k % 2)
        j.velocity = [float(k) - 2.5, 7.0][:k % 3]
        imu = Imu()
        imu.header = v.header
        imu.orientation.x, imu.orientation.y, imu.orientation.z = 0.1, -0.2, 0.3 * k
        imu.orientation_covariance[8] = 9.0
        imu.angular_velocity.x, imu.angular_velocity.z = -1e-3, float(k)
        stamp = (k - 2) * 1_000_000_000 + 123_456_789 + k
        o, w = imu.orientation, imu.angular_velocity
        expected = (
            (read_vector3_stamped(serialize_message(v)), (stamp, (v.vector.x, -2.0, 1e-300))),
            (read_joint_velocity(serialize_message(j)), (stamp, tuple(j.velocity))),
            (read_imu(serialize_message(imu)), (stamp, (o.x, o.y, o.z, o.w), (w.x, w.y, w.z))))
        if any(got != want for got, want in expected):
            return False
    return True
