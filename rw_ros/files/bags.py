"""Bags: rosbag2 directories with MCAP storage, written and read through `rosbags`.

What the wheel's topics hold is `rw_ros.interface.telemetry`'s table; this module moves messages in
and out of bags. Nothing here imports rclpy at module level: the writer takes serialized messages
(from a raw subscription, or ``serialize_message``).

Writing (`BagWriter`) survives SIGKILL: every `flush` (the recorder calls it twice a second)
ends the pending MCAP chunk, hands it to the operating system and rewrites ``metadata.yaml``;
a chunk is also ended at CHUNK_BYTES. It survives a full disk: a write the system refuses
(ENOSPC, EFBIG past ``ulimit -f``) cuts the file after its last chunk handed over whole, ends it
readable and raises `BagWriteError` naming the file and the error.
rosbags' MCAP writer on its own keeps up to 1 MiB of messages in memory and writes the summary,
footer and ``metadata.yaml`` only on close, so a killed process would leave a file no reader
opens. A bag cut off that way is refused by `open_bag` as truncated until `repair_bag` rewrites
its complete chunks into a whole bag (``rw-ros record --repair DIR``; ``ros2 bag reindex`` is
the ROS 2 counterpart).
"""

from __future__ import annotations

import errno
import importlib.metadata
import os
import re
import shutil
import struct
import tempfile
from collections import deque
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from rosbags.interfaces import (
    Connection,
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.errors import ReaderError, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, TypesysError, get_typestore
from rosbags.typesys.store import Typestore

from rw_ros.files.paths import STORAGE_SUFFIXES
from rw_ros.interface import telemetry
from rw_ros.interface.closed_loop import IMU_TOPIC, SPACECRAFT_TELEMETRY
from rw_ros.interface.names import STATUS_TOPIC
from rw_ros.interface.telemetry import (
    FLOAT64,
    JOINT_STATES_TOPIC,
    MOMENTUM_TOPIC,
    WHEEL_TELEMETRY,
    QosSpec,
    wheel_namespace,
)
from rw_ros.params.input_files import open_regular

BAG_VERSION = 9
"""rosbag2 metadata version written (the one of ROS 2 Jazzy and Kilted)."""

MCAP_MAGIC = b'\x89MCAP0\r\n'
MCAP_END = (struct.pack('<BQI', 0x0F, 4, 0) + struct.pack('<BQQQI', 0x02, 20, 0, 0, 0)
            + MCAP_MAGIC)
"""DataEnd, then a footer without summary, then the magic: readers then scan the chunks."""
CHUNK_BYTES = 2**19
"""A chunk is ended once it holds this many bytes (below rosbags' own 1 MiB, so that every
chunk end is one `BagWriter` knows is complete)."""

_YAML_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)

class BagError(ValueError):
    """A bag that cannot be read or written: not a bag, truncated, or without what is needed."""


class BagWriteError(BagError):
    """The system refused a write (a full disk): the bag is closed readable up to the last
    complete chunk; the message names the file, the error and the messages kept."""


def leading_stamp(store: Typestore, msgtype: str) -> bool:
    """Whether a type starts with a stamp (a std_msgs/Header or a builtin_interfaces/Time)."""
    fields = store.fielddefs.get(msgtype, ((), ()))[1]
    return bool(fields) and fields[0][1][0] == Nodetype.NAME and fields[0][1][1] in (
        'std_msgs/msg/Header', 'builtin_interfaces/msg/Time')


def typestore() -> Typestore:
    """The rosbags type store of the installed ROS 2 distribution (Kilted, else Jazzy)."""
    try:
        importlib.metadata.version('ros-kilted-rclpy')
        return get_typestore(Stores.ROS2_KILTED)
    except importlib.metadata.PackageNotFoundError:
        return get_typestore(Stores.ROS2_JAZZY)


UNKNOWN_DISTRO = 'unknown'
"""`ros_distro` of a bag written where no ROS 2 distribution can be told."""


def ros_distro() -> str:
    """The ROS 2 distribution this session runs, as rosbag2 writes it into a bag's metadata.

    The distribution of the installed rclpy wheel (`ros-<distro>-rclpy`, the PyPI install), else
    `ROS_DISTRO` (what a sourced /opt/ros/<distro>/setup.bash exports), else UNKNOWN_DISTRO.
    """
    for distro in ('kilted', 'jazzy'):
        try:
            importlib.metadata.version(f'ros-{distro}-rclpy')
            return distro
        except importlib.metadata.PackageNotFoundError:
            pass
    return os.environ.get('ROS_DISTRO', '').strip() or UNKNOWN_DISTRO


def _set_ros_distro(metadata: Path) -> None:
    """Replace rosbags' own `ros_distro: rosbags` in a closed bag's metadata.yaml by ros_distro().

    rosbags' writer has no option for it; the rest of the file stays as rosbags wrote it.
    """
    text = metadata.read_text(encoding='utf-8')
    fixed = re.sub(r'^(\s*ros_distro:) rosbags$', rf'\g<1> {ros_distro()}', text,
                   flags=re.MULTILINE)
    if fixed != text:
        tmp = metadata.with_name('metadata.yaml.tmp')
        tmp.write_text(fixed, encoding='utf-8')
        tmp.replace(metadata)


# ---------------------------------------------------------------------------------- QoS
def qos(reliable: bool = True, depth: int = 10, transient_local: bool = False,
        keep_all: bool = False) -> Qos:
    """A rosbags QoS profile as ``metadata.yaml`` records a publisher's offered QoS."""
    infinite = QosTime(9223372036, 854775807)  # rmw's "infinite", as rosbag2 writes it
    return Qos(QosHistory.KEEP_ALL if keep_all else QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               infinite, infinite, QosLiveliness.AUTOMATIC, infinite, False)


def qos_from_policies(history: int, depth: int, reliability: int, durability: int,
                      deadline_ns: int, lifespan_ns: int, liveliness: int, lease_ns: int) -> Qos:
    """A rosbags QoS profile from rmw's policy numbers and durations (ns; 0 = unset)."""
    def duration(ns: int) -> QosTime:
        sec, nsec = divmod(int(ns), 1_000_000_000)
        return QosTime(sec, nsec)

    return Qos(QosHistory(history), int(depth), QosReliability(reliability),
               QosDurability(durability), duration(deadline_ns), duration(lifespan_ns),
               QosLiveliness(liveliness), duration(lease_ns), False)


def bag_qos(spec: QosSpec) -> Qos:
    """The rosbags QoS of an interface QoS (`rw_ros.interface.telemetry.QosSpec`)."""
    return qos(reliable=spec.reliable, depth=spec.depth, transient_local=spec.transient_local)


TELEMETRY_QOS = bag_qos(telemetry.TELEMETRY_QOS)
"""What wheel_node offers on its telemetry topics, as a bag records it."""
COMMAND_QOS = qos(reliable=True, depth=10)
"""What a typical command publisher offers."""


# ---------------------------------------------------------------------------------- writing
@dataclass(frozen=True)
class _Committed:
    """What the MCAP file holds up to `end` once a chunk has been handed over whole."""

    end: int
    counts: dict[int, int]
    min_ns: int
    max_ns: int


class BagWriter:
    """A rosbag2 directory (MCAP) being written: topics added on first use, flushed on demand.

    Use as a context manager; leaving it on an exception removes the half-written directory.
    A write the system refuses raises `BagWriteError` with the bag closed readable (`_salvage`).
    """

    def __init__(self, path: str | Path, store: Typestore | None = None) -> None:
        self.path = Path(path)
        self.store = store if store is not None else typestore()
        if self.path.exists():
            raise BagError(f'{str(self.path)!r} exists already; a bag is written into a new '
                           'directory')
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._connections: dict[str, Connection] = {}
        self._committed: deque[_Committed] = deque(maxlen=3)
        self.bytes_written = 0
        self._open = False

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        elif not isinstance(exc, BagWriteError):  # that one leaves what it kept readable
            self.abort()

    def open(self) -> None:
        """Create the directory and the MCAP file."""
        try:
            self._writer.open()
        except WriterError as exc:
            raise BagError(str(exc)) from None
        self._open = True
        self._guarded(self._commit)

    @property
    def file(self) -> Path:
        """The MCAP file."""
        return self.path / f'{self.path.name}.mcap'

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> type name of every topic added so far."""
        return {t: c.msgtype for t, c in self._connections.items()}

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self._writer.counts.values())

    def counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        return {t: self._writer.counts[c.id] for t, c in self._connections.items()}

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = (),
                  msgdef: str | None = None) -> None:
        """Add a topic (once); ``msgdef`` for a type the type store does not know."""
        if topic in self._connections:
            return
        if msgdef is None and msgtype not in self.store.fielddefs:
            raise BagError(f'{topic}: type {msgtype!r} is unknown to the rosbags type store')
        try:
            if msgdef is not None and msgtype not in self.store.fielddefs:
                from rosbags.typesys import get_types_from_msg
                self.store.register(get_types_from_msg(msgdef, msgtype))
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self.store, offered_qos_profiles=list(offered_qos))
        except (KeyError, ValueError, TypesysError, WriterError) as exc:
            raise BagError(f'{topic}: cannot add type {msgtype!r}: {exc}') from None

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Write one serialized (CDR) message of an added topic at receive time ``log_time_ns``."""
        self._guarded(self._writer.write, self._connections[topic], int(log_time_ns), data)
        self.bytes_written += len(data)
        if self._writer.storage.chunk.bio.tell() > CHUNK_BYTES:
            self._guarded(self._commit)

    def write_message(self, topic: str, log_time_ns: int, msg: Any,
                      msgtype: str | None = None) -> None:
        """Serialize a rosbags message object (its ``__msgtype__``) and write it."""
        msgtype = msgtype or msg.__msgtype__
        self.add_topic(topic, msgtype, [COMMAND_QOS if msgtype == FLOAT64 else TELEMETRY_QOS])
        self.write(topic, log_time_ns, self.store.serialize_cdr(msg, msgtype))

    def flush(self) -> None:
        """Put everything written so far into the file and ``metadata.yaml`` (SIGKILL-safe).

        Relies on rosbags 0.11's MCAP writer (``close_chunk``, ``bio``; pinned in
        requirements.txt; test_bags_record's SIGKILL test fails if that changes).
        """
        if self._writer.storage is None:
            return
        self._guarded(self._commit)
        self._guarded(self._write_metadata, self._committed[-1])

    def _commit(self) -> None:
        """End the pending chunk (never one without messages: its time range would be invalid),
        hand the file's buffer to the operating system, and note how far the file is whole."""
        w = self._writer
        if w.storage.chunk.msgs:
            w.storage.close_chunk()
        w.storage.bio.flush()
        self._committed.append(_Committed(w.storage.bio.tell(), dict(w.counts),
                                          w.min_timestamp, w.max_timestamp))

    def _guarded(self, action: Any, *args: Any) -> None:
        """Run a writing step; on an OSError (a full disk), salvage and raise BagWriteError."""
        try:
            action(*args)
        except OSError as exc:
            kept = self._salvage()
            code = errno.errorcode.get(exc.errno or 0, 'OSError')
            raise BagWriteError(f'{self.file}: {exc.strerror or exc} ({code}): closed with the '
                                f'{kept} messages of its complete chunks') from None

    def _salvage(self) -> int:
        """Cut the file after its last complete chunk and end it there (a chunk earlier when
        even the end does not fit); ``metadata.yaml`` to match. The messages kept."""
        storage, self._writer.storage = self._writer.storage, None  # rosbags writes no more
        self._open = False
        try:
            if storage is not None:
                storage.bio.close()
        except OSError:
            pass  # the buffer the system refused
        for committed in reversed(self._committed):
            try:
                with self.file.open('r+b') as f:
                    f.truncate(committed.end)
                    f.seek(committed.end)
                    f.write(MCAP_END)
            except OSError:
                os.truncate(self.file, committed.end)  # no part of an end left behind
                continue
            try:
                self._write_metadata(committed)
            except OSError:
                (self.path / 'metadata.yaml.tmp').unlink(missing_ok=True)
            return sum(committed.counts.values())
        return 0

    def _write_metadata(self, committed: _Committed) -> None:
        """``metadata.yaml`` of what the file holds (rosbags writes the final one)."""
        w = self._writer
        count = sum(committed.counts.values())
        start = committed.min_ns if count else 0
        duration = max(0, committed.max_ns - committed.min_ns) if count else 0
        name = self.file.name
        info = {
            'version': w.version, 'storage_identifier': 'mcap', 'relative_file_paths': [name],
            'duration': {'nanoseconds': duration}, 'starting_time': {
                'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': dump_qos_v9(
                                        c.ext.offered_qos_profiles),
                                    'type_description_hash': c.digest},
                 'message_count': committed.counts[c.id]}
                for c in w.connections if c.id in committed.counts],
            'compression_format': '', 'compression_mode': '',
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': None, 'ros_distro': ros_distro(),
        }
        # PyYAML's C emitter: ruamel (rosbags' own, for the final file) takes about 0.2 s here,
        # twice a second, on the recorder's one thread.
        text = yaml.dump({'rosbag2_bagfile_information': info}, Dumper=_YAML_DUMPER,
                         default_flow_style=False)
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(text, encoding='utf-8')
        tmp.replace(self.path / 'metadata.yaml')

    def close(self) -> None:
        """Write the MCAP summary and footer and the final ``metadata.yaml``."""
        if self._open:
            self._guarded(self._commit)
            self._guarded(self._writer.close)
            try:
                _set_ros_distro(self.path / 'metadata.yaml')
            except OSError:  # the bag is closed and readable; only its ros_distro stays rosbags'
                pass
            self._open = False

    def abort(self) -> None:
        """Stop writing and remove the directory (nothing half-written left behind)."""
        if self._open:
            self._open = False
            self._writer.abort()
        shutil.rmtree(self.path, ignore_errors=True)


def quiet_message_support() -> None:
    """Import rclpy's message type support with lark's ``sre_*`` DeprecationWarnings ignored.

    rosidl_generator_py's parser dependency (lark) imports the deprecated ``sre_parse``: a
    third-party warning that a ``-W error`` run (the test suite) would turn into a failure at the
    first message serialized.
    """
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings('ignore', r"module 'sre_\w+' is deprecated", DeprecationWarning)
        import rosidl_generator_py  # noqa: F401


def write_messages(path: str | Path, records: Iterable[tuple[str, int, Any]],
                   offered_qos: Mapping[str, Sequence[Qos]] | None = None) -> int:
    """Write (topic, receive time ns, rclpy message) records as a bag; return the count.

    The type name comes from the message class; messages are serialized with rclpy, exactly as
    they travel. A record that fails removes the directory again.
    """
    from rclpy.serialization import serialize_message

    quiet_message_support()
    count = 0
    with BagWriter(path) as bag:
        for topic, t_ns, msg in records:
            if topic not in bag.topics:
                msgtype = rclpy_type_name(type(msg))
                default = [COMMAND_QOS if msgtype == FLOAT64 else TELEMETRY_QOS]
                bag.add_topic(topic, msgtype, (offered_qos or {}).get(topic, default))
            bag.write(topic, t_ns, serialize_message(msg))
            count += 1
    return count


def rclpy_type_name(msg_class: type) -> str:
    """``pkg/msg/Name`` of a generated rclpy message class."""
    package = msg_class.__module__.split('.')[0]
    return f'{package}/msg/{msg_class.__name__}'


# ---------------------------------------------------------------------------------- reading
class Messages(Mapping[str, list[tuple[int, Any]]]):
    """Topic -> [(receive time ns, message)], deserialized on first access to each topic.

    Plots read a few topics of a large bag; a DiagnosticArray takes rosbags about 0.1 ms.
    """

    def __init__(self, raw: dict[str, list[tuple[int, bytes]]], types: dict[str, str],
                 store: Typestore) -> None:
        self._raw = raw
        self._types = types
        self._store = store
        self._decoded: dict[str, list[tuple[int, Any]]] = {}

    def __getitem__(self, topic: str) -> list[tuple[int, Any]]:
        if topic not in self._raw:
            raise KeyError(topic)
        if topic not in self._decoded:
            kind = self._types[topic]
            try:
                self._decoded[topic] = [(t, self._store.deserialize_cdr(raw, kind))
                                        for t, raw in self._raw[topic]]
            except (KeyError, ValueError, IndexError, struct.error) as exc:
                raise BagError(f'{topic} [{kind}]: a message does not decode: {exc}') from None
        return self._decoded[topic]

    def raw(self, topic: str) -> list[tuple[int, bytes]]:
        """The (receive time ns, serialized CDR bytes) of a topic, as the bag stores them."""
        return self._raw[topic]

    def __iter__(self) -> Iterator[str]:
        return iter(self._raw)

    def __len__(self) -> int:
        return len(self._raw)


@dataclass
class Bag:
    """A bag read into memory: per topic its type and its (receive time ns, message) list."""

    path: Path
    types: dict[str, str]
    messages: Mapping[str, list[tuple[int, Any]]]
    metadata: dict[str, Any]

    def wheels(self) -> list[str]:
        """Namespaces of the wheels in the bag ('' for the root), sorted."""
        out = []
        for topic, msgtype in self.types.items():
            ns = wheel_namespace(topic)
            if ns is not None and msgtype == WHEEL_TELEMETRY[JOINT_STATES_TOPIC]:
                if f'{ns}/{MOMENTUM_TOPIC}' in self.types or f'{ns}/{STATUS_TOPIC}' in self.types:
                    out.append(ns)
        return sorted(out)

    def has_closed_loop(self) -> bool:
        """Whether the bag holds the spacecraft's ``imu`` (sensor_msgs/Imu)."""
        return any(t.rsplit('/', 1)[-1] == IMU_TOPIC and m == SPACECRAFT_TELEMETRY[IMU_TOPIC]
                   for t, m in self.types.items())


def _bag_dir(path: Path) -> Path:
    if path.suffix.lower() in STORAGE_SUFFIXES or path.name == 'metadata.yaml':
        return path.parent
    return path


def mcap_complete_end(path: Path) -> tuple[int, bool]:
    """(end of the last whole record, whether the file ends with a footer and magic)."""
    with open_regular(path, 'bag file', BagError) as f:  # a FIFO named *.mcap is not waited on
        size = os.fstat(f.fileno()).st_size
        if f.read(8) != MCAP_MAGIC:
            return 0, False
        f.seek(max(8, size - 37))
        tail = f.read()
        complete = len(tail) == 37 and tail.endswith(MCAP_MAGIC) and tail[0] == 0x02
        pos = len(MCAP_MAGIC)
        while pos + 9 <= size:
            f.seek(pos)
            op, length = struct.unpack('<BQ', f.read(9))
            if op == 0x02 or pos + 9 + length > size:  # the footer, or a record cut off
                break
            pos += 9 + length
    return pos, complete


def open_bag(path: str | Path, topics: Iterable[str] | None = None) -> Bag:
    """Read a bag (of rw-ros record, ros2 bag record or rw-ros simulate) into a `Bag`.

    Raises BagError, one line: not a bag, truncated (with the repair command), unreadable.
    """
    src = Path(path)
    directory = _bag_dir(src)
    if not (directory / 'metadata.yaml').is_file():
        raise BagError(f'{str(src)!r} is not a rosbag2 directory (no metadata.yaml)')
    for mcap in directory.glob('*.mcap'):
        _, complete = mcap_complete_end(mcap)
        if not complete:
            raise BagError(f'{str(src)!r} is truncated ({mcap.name} has no MCAP footer: the '
                           f'recorder was killed?); `rw-ros record --repair {directory}` '
                           'recovers its complete chunks')
    store = typestore()
    wanted = set(topics) if topics is not None else None
    try:
        with Reader(directory) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            for c in reader.connections:
                if c.msgtype not in store.fielddefs and c.msgdef.data:
                    from rosbags.typesys import get_types_from_msg
                    store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            raw_messages: dict[str, list[tuple[int, bytes]]] = {t: [] for t in types}
            for conn, t_ns, raw in reader.messages(connections=conns):
                raw_messages[conn.topic].append((t_ns, raw))
            messages = Messages(raw_messages, types, store)
            metadata = {'message_count': reader.message_count, 'duration_ns': reader.duration,
                        'start_time_ns': reader.start_time if reader.message_count else 0}
    except (ReaderError, KeyError, ValueError, struct.error) as exc:
        raise BagError(f'{str(src)!r}: cannot read the bag: {exc}') from None
    except OSError as exc:
        raise BagError(f'{str(src)!r}: cannot read the bag: {exc.strerror}') from None
    return Bag(directory, types, messages, metadata)


def repair_bag(path: str | Path) -> int:
    """Rewrite a bag cut off by SIGKILL from its complete chunks; return the messages kept.

    The MCAP file is cut after its last whole record, given an end, read by scanning, and
    written again as a complete bag (summary, footer, counts in ``metadata.yaml``).
    """
    directory = _bag_dir(Path(path))
    files = sorted(directory.glob('*.mcap'))
    if not (directory / 'metadata.yaml').is_file() or len(files) != 1:
        raise BagError(f'{str(path)!r}: not a bag written by rw-ros record (expected '
                       'metadata.yaml and one .mcap file)')
    end, complete = mcap_complete_end(files[0])
    if complete:
        return open_bag(directory).metadata['message_count']
    if end <= len(MCAP_MAGIC):
        raise BagError(f'{str(path)!r}: {files[0].name} holds no complete MCAP record')
    with tempfile.TemporaryDirectory(dir=directory.parent) as tmp:
        cut = Path(tmp, 'cut')
        cut.mkdir()
        shutil.copy(directory / 'metadata.yaml', cut / 'metadata.yaml')
        with files[0].open('rb') as src, (cut / files[0].name).open('wb') as dst:
            dst.write(src.read(end))
            dst.write(MCAP_END)
        fixed = Path(tmp, 'fixed')
        kept = 0
        try:
            with Reader(cut) as reader, BagWriter(fixed) as out:
                for c in reader.connections:
                    out.add_topic(c.topic, c.msgtype, c.ext.offered_qos_profiles, c.msgdef.data)
                for conn, t_ns, raw in reader.messages():
                    out.write(conn.topic, t_ns, raw)
                    kept += 1
        except (ReaderError, WriterError) as exc:
            raise BagError(f'{str(path)!r}: cannot recover the bag: {exc}') from None
        (fixed / 'fixed.mcap').rename(fixed / files[0].name)
        _rename_in_metadata(fixed / 'metadata.yaml', 'fixed.mcap', files[0].name)
        backup = directory.with_name(directory.name + '.killed')
        directory.rename(backup)
        fixed.rename(directory)
        shutil.rmtree(backup)
    return kept


def _rename_in_metadata(path: Path, old: str, new: str) -> None:
    path.write_text(path.read_text(encoding='utf-8').replace(old, new), encoding='utf-8')


def iter_topic(bag: Bag, suffix: str) -> Iterator[tuple[str, list[tuple[int, Any]]]]:
    """(topic, messages) of every topic whose last name part(s) equal ``suffix``."""
    for topic, msgs in bag.messages.items():
        if topic == suffix or topic.endswith('/' + suffix.lstrip('/')):
            yield topic, msgs
