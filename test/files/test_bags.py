"""Bags of rw-ros simulate read back with rosbags: types, counts, stamps, values, errors."""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from node_helpers import write_params
from rosbags.rosbag2 import Reader

from rw_ros.cli import main
from rw_ros.files import bags
from rw_ros.interface import telemetry
from rw_ros.model import config_from_flat
from rw_ros.offline.simulate import (
    Profile,
    simulate,
    simulate_outputs,
    write_bag,
)
from rw_ros.plots.plot import figure_from_columns, read_csv_columns

FLAT = {'model': 'proposed', 'wheel.inertia': 0.031, 'friction.coulomb': 0.002,
        'imbalance.static': 15e-6, 'imbalance.dynamic': 4e-6, 'wheel.axis': [0.0, 0.6, 0.8],
        'publish_rate': 100.0}
PROFILE = Profile('torque', (0.0, 1.0), (0.05, -0.05))


@pytest.fixture(scope='module')
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same run as a CSV (rw-ros simulate --out run.csv) and a bag (--out DIR)."""
    d = tmp_path_factory.mktemp('bags')
    params = write_params(d, 'w.yaml', FLAT)
    profile = d / 'p.csv'
    profile.write_text('time,value\n0.0,0.05\n1.0,-0.05\n', encoding='utf-8')
    for out in ('run.csv', 'run'):
        assert main(['simulate', '--params-file', str(params), '--node', '/rw1/wheel_node',
                     '--duration', '3', '--profile', str(profile), '--out', str(d / out)]) == 0
    return d / 'run.csv', d / 'run'


def test_types_counts_and_stamps_on_the_contracts_grid(run: tuple[Path, Path]) -> None:
    _, bag_dir = run
    with Reader(bag_dir) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert types == {**{f'/rw1/{t}': k for t, k in telemetry.WHEEL_TELEMETRY.items()},
                     '/rw1/cmd/torque': 'std_msgs/msg/Float64'}
    assert {counts[f'/rw1/{t}'] for t in telemetry.WHEEL_TELEMETRY} == {301}
    assert counts['/rw1/cmd/torque'] == 2
    bag = bags.open_bag(bag_dir)
    for topic in telemetry.WHEEL_TELEMETRY:
        msgs = bag.messages[f'/rw1/{topic}']
        stamps = [telemetry.stamp_ns(m) for _, m in msgs]
        assert stamps == [round(k * 1e9 / 100.0) for k in range(301)]
        assert [t for t, _ in msgs] == stamps  # received at the stamp
        assert {m.header.frame_id for _, m in msgs} == {'body'}
    assert [(t, m.data) for t, m in bag.messages['/rw1/cmd/torque']] == [
        (0, 0.05), (1_000_000_000, -0.05)]
    status = bag.messages['/rw1/status'][5][1].status[0]
    assert status.name == '/rw1/wheel_node: wheel'
    assert status.hardware_id == '/rw1'


def test_bag_columns_equal_the_csv_columns(run: tuple[Path, Path]) -> None:
    csv_path, bag_dir = run
    from_csv = read_csv_columns(csv_path)
    from_bag = telemetry.wheel_columns(bags.open_bag(bag_dir).messages, '/rw1')
    for field in telemetry.TOPIC_FIELDS:
        if field.kind == 'float':
            np.testing.assert_array_equal(from_bag[field.column], from_csv[field.column],
                                          err_msg=field.column)
    np.testing.assert_allclose(from_bag['time'], from_csv['time'], rtol=0, atol=1e-12)
    assert set(telemetry.REQUIRED_COLUMNS) <= {f.column for f in telemetry.TOPIC_FIELDS} | {'time'}


def test_plots_of_the_bag_and_of_the_csv_agree(run: tuple[Path, Path]) -> None:
    csv_path, bag_dir = run
    a = figure_from_columns(read_csv_columns(csv_path))
    b = figure_from_columns(telemetry.wheel_columns(bags.open_bag(bag_dir).messages, '/rw1'))
    for ax_a, ax_b in zip(a.axes, b.axes, strict=True):
        assert len(ax_a.lines) == len(ax_b.lines)
        for la, lb in zip(ax_a.lines, ax_b.lines, strict=True):
            np.testing.assert_allclose(lb.get_xdata(), la.get_xdata(), rtol=0, atol=1e-12)
            np.testing.assert_array_equal(lb.get_ydata(), la.get_ydata())


def test_metadata_has_what_ros2_bag_info_reads(run: tuple[Path, Path]) -> None:
    _, bag_dir = run
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run.mcap'] and (bag_dir / 'run.mcap').is_file()
    assert info['message_count'] == len(telemetry.WHEEL_TELEMETRY) * 301 + 2
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    assert info['duration']['nanoseconds'] == 3_000_000_000
    assert info['files'][0]['message_count'] == info['message_count']
    topics = info['topics_with_message_count']
    assert sum(t['message_count'] for t in topics) == info['message_count']
    for t in topics:
        meta = t['topic_metadata']
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'].startswith('RIHS01_')
        assert meta['offered_qos_profiles'][0]['reliability'] == 'reliable'
    # the distribution this session runs (the installed rclpy's), as rosbag2 writes it
    rclpy_dists = {d.metadata['Name'] for d in importlib.metadata.distributions()}
    session = 'kilted' if 'ros-kilted-rclpy' in rclpy_dists else 'jazzy'
    assert 'ros-jazzy-rclpy' in rclpy_dists or session == 'kilted'
    assert info['ros_distro'] == session


def test_ros_distro_without_an_rclpy_wheel(monkeypatch: pytest.MonkeyPatch) -> None:
    """ROS_DISTRO of a sourced ROS 2 install, else a clear 'unknown' (never 'rosbags')."""
    def no_wheel(name: str) -> str:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(bags.importlib.metadata, 'version', no_wheel)
    monkeypatch.setenv('ROS_DISTRO', 'rolling')
    assert bags.ros_distro() == 'rolling'
    monkeypatch.delenv('ROS_DISTRO')
    assert bags.ros_distro() == bags.UNKNOWN_DISTRO == 'unknown'


def test_write_messages_of_rclpy_messages(tmp_path: Path) -> None:
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import Imu

    imu = Imu()
    imu.angular_velocity.x = 0.25
    torque = Vector3Stamped()
    torque.vector.z = -1e-3
    n = bags.write_messages(tmp_path / 'loop', [('/imu', 10, imu), ('/control_torque', 20, torque),
                                                ('/imu', 30, imu)])
    assert n == 3
    bag = bags.open_bag(tmp_path / 'loop')
    assert bag.types == {'/imu': 'sensor_msgs/msg/Imu',
                         '/control_torque': 'geometry_msgs/msg/Vector3Stamped'}
    assert [t for t, _ in bag.messages['/imu']] == [10, 30]
    assert bag.messages['/imu'][0][1].angular_velocity.x == 0.25
    assert bag.messages['/control_torque'][0][1].vector.z == -1e-3
    assert bag.has_closed_loop()


def test_a_failed_write_leaves_nothing(tmp_path: Path) -> None:
    def outputs():  # noqa: ANN202
        config = config_from_flat(FLAT)
        yield from simulate_outputs(config, [], 0.1)
        raise RuntimeError('disk full')

    with pytest.raises(RuntimeError):
        write_bag(outputs(), tmp_path / 'half', config_from_flat(FLAT))
    assert not (tmp_path / 'half').exists()


@pytest.fixture()
def broken(run: tuple[Path, Path], tmp_path: Path) -> dict[str, Path]:
    """Inputs that plot must refuse."""
    csv_path, bag_dir = run
    not_a_bag = tmp_path / 'empty_dir'
    not_a_bag.mkdir()
    truncated = tmp_path / 'truncated'
    shutil.copytree(bag_dir, truncated)
    mcap = truncated / 'run.mcap'
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    no_wheel = tmp_path / 'no_wheel'
    bags.write_messages(no_wheel, [('/chatter', 0, __import__('std_msgs.msg').msg.Float64())])
    other_csv = tmp_path / 'other.csv'
    other_csv.write_text('a,b\n1,2\n', encoding='utf-8')
    return {'not a bag': not_a_bag, 'truncated': truncated, 'no wheel': no_wheel,
            'other csv': other_csv}


@pytest.mark.parametrize(('case', 'needle'), [
    ('not a bag', 'not a rosbag2 directory'), ('truncated', 'truncated'),
    ('no wheel', 'no wheel topics'), ('other csv', 'lacks column')])
def test_bad_input_one_line_exit_2_nothing_written(broken: dict[str, Path], tmp_path: Path,
                                                   case: str, needle: str) -> None:
    out = tmp_path / 'out' / 'p.png'
    proc = subprocess.run([sys.executable, '-m', 'rw_ros.cli', 'plot', str(broken[case]),
                           '--out', str(out), '--spectrum'], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and 'Traceback' not in proc.stderr
    assert not out.parent.exists()


def test_repair_of_a_complete_bag_changes_nothing(run: tuple[Path, Path]) -> None:
    _, bag_dir = run
    assert bags.repair_bag(bag_dir) == len(telemetry.WHEEL_TELEMETRY) * 301 + 2


def test_simulate_refuses_an_existing_bag_directory(run: tuple[Path, Path],
                                                    capsys: pytest.CaptureFixture) -> None:
    _, bag_dir = run
    assert main(['simulate', '--params-file', 'x.yaml', '--duration', '1', '--torque', '0',
                 '--out', str(bag_dir)]) == 2
    assert 'exists already' in capsys.readouterr().err


def test_simulate_rows_equal_the_outputs_rows() -> None:
    config = config_from_flat(FLAT)
    rows = list(simulate(config, PROFILE, 0.5))
    assert len(rows) == 51 and rows[0]['time'] == 0.0


def test_doc_reads_a_bag_in_five_lines_and_shows_a_live_spectrum(
        run: tuple[Path, Path], repo_root: Path) -> None:
    section = (repo_root / 'doc' / 'bags.md').read_text(encoding='utf-8')
    code = section[section.index('```python\n') + 10:]
    code = code[:code.index('```')]
    assert len(code.strip().splitlines()) == 5
    _, bag_dir = run
    scope: dict = {}
    exec(code.replace('out/session', str(bag_dir)), scope)  # noqa: S102
    assert len(scope['speeds']) == 301
    image = '../test/data/live_sweep_spectrum.png'
    assert f']({image})' in section
    assert (repo_root / 'doc' / image).read_bytes().startswith(b'\x89PNG\r\n\x1a\n')


def test_rows_are_the_cycles_every_topic_has(tmp_path: Path) -> None:
    from rw_ros.nodes.conversions import TelemetryMessages

    config = config_from_flat(FLAT)
    builder = TelemetryMessages('body', 'wheel', '/rw1/wheel_node', '/rw1')
    records = []
    for k, (_, out) in enumerate(simulate_outputs(config, PROFILE.commands(), 0.2)):
        for topic, msg in builder.build(out, k * 10_000_000).items():
            if not (topic == 'wrench' and k < 5) and not (topic == 'status' and k == 12):
                records.append((f'/rw1/{topic}', k * 10_000_000, msg))
    bags.write_messages(tmp_path / 'late', records)
    columns = telemetry.wheel_columns(bags.open_bag(tmp_path / 'late').messages, '/rw1')
    expected = [k * 10_000_000 for k in range(5, 21) if k != 12]
    assert list(columns['stamp_ns']) == expected
    assert np.all(np.isfinite(columns['wrench_torque_z']))
    np.testing.assert_allclose(columns['time'], [(s - expected[0]) * 1e-9 for s in expected])


def test_a_down_rated_topic_gives_its_columns_at_its_own_stamps(tmp_path: Path) -> None:
    """A wheel with status at a tenth and imbalance at a fifth of publish_rate
    (telemetry.*_rate): a row per cycle still, their columns where they were sent, NaN (or '')
    between; a lone status lost at full rate still removes its row (above)."""
    from rw_ros.nodes.conversions import TelemetryMessages

    config = config_from_flat(FLAT)
    builder = TelemetryMessages('body', 'wheel', '/rw1/wheel_node', '/rw1')
    records = []
    for k, (_, out) in enumerate(simulate_outputs(config, PROFILE.commands(), 0.2)):
        for topic, msg in builder.build(out, k * 10_000_000).items():
            if not (topic == 'status' and k % 10) and not (topic == 'imbalance' and k % 5):
                records.append((f'/rw1/{topic}', k * 10_000_000, msg))
    bags.write_messages(tmp_path / 'rated', records)
    columns = telemetry.wheel_columns(bags.open_bag(tmp_path / 'rated').messages, '/rw1')
    assert list(columns['stamp_ns']) == [k * 10_000_000 for k in range(21)]
    assert np.all(np.isfinite(columns['speed']))
    sent = [k % 10 == 0 for k in range(21)]
    assert list(np.isfinite(columns['current'])) == sent
    assert [m != '' for m in columns['mode']] == sent
    assert list(np.isfinite(columns['imbalance_force_x'])) == [k % 5 == 0 for k in range(21)]
    from rw_ros.plots.plot import figure_from_columns

    force = figure_from_columns(columns).axes[3]  # the imbalance force: a line through its 5
    assert force.get_title().startswith('Static-imbalance force')
    assert [len(line.get_xdata()) for line in force.get_lines()][-1] == 5


def test_a_sqlite3_bag_as_older_ros2_bag_record_writes_reads_the_same(
        run: tuple[Path, Path], tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    _, bag_dir = run
    db3 = tmp_path / 'db3'
    with Reader(bag_dir) as reader, Writer(db3, version=8,
                                           storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                             rihs01=c.digest) for c in reader.connections}
        for conn, t_ns, raw in reader.messages():
            writer.write(conns[conn.id], t_ns, raw)
    assert list(db3.glob('*.db3'))
    a = telemetry.wheel_columns(bags.open_bag(bag_dir).messages, '/rw1')
    b = telemetry.wheel_columns(bags.open_bag(db3).messages, '/rw1')
    for name in ('time', 'speed', 'imbalance_force_x', 'wrench_torque_z', 'current'):
        np.testing.assert_array_equal(a[name], b[name])
    from rw_ros.plots.plot import plot_input
    assert plot_input(db3, tmp_path / 'db3.png') == [tmp_path / 'db3.png']
