"""The interface tables (rw_ros.interface) against what uses them: the core's Output, the message
builders, the CDR encoders, wheel_node's publishers, the bag readers and doc/interface.md.

Each check compares one consumer with the table, so that a field or topic added, renamed or
dropped in one place and not in the other fails here, by name.
"""

from __future__ import annotations

import dataclasses
import math
import re
from itertools import groupby
from pathlib import Path

import numpy as np
import pytest
from rclpy.qos import HistoryPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from rw_ros.files import bags
from rw_ros.files.paths import is_bag, is_csv_target
from rw_ros.interface import closed_loop, telemetry
from rw_ros.interface.telemetry import STATUS_TOPIC, TOPIC_FIELDS, WHEEL_FIELDS, WHEEL_TELEMETRY
from rw_ros.model import Wheel, config_from_flat
from rw_ros.model.wheel import Output
from rw_ros.nodes import wheel_node
from rw_ros.nodes.conversions import TelemetryMessages, status_values
from rw_ros.offline.simulate import output_row

DOC = Path(__file__).resolve().parents[2] / 'doc' / 'interface.md'
NOT_COLUMNS = {'time_s', 'bus_power_regen_w', 'rejected_commands', 'clipped_commands'}
"""Output attributes that are no CSV column (time is the row's; the counters are status's)."""


def distinct_output() -> Output:
    """A wheel's output with every number distinct and non-trivial, lists non-empty."""
    c = config_from_flat({'model': 'proposed', 'wheel.inertia': 0.031}, 'test')
    out = Wheel(c, '/rw1').initial_output()
    values: dict[str, object] = {}
    for i, f in enumerate(dataclasses.fields(out)):
        v = getattr(out, f.name)
        x = (i + 1) * math.pi / 7.0
        if isinstance(v, bool):
            values[f.name] = True
        elif isinstance(v, float):
            values[f.name] = x
        elif isinstance(v, int):
            values[f.name] = 100 + i
        elif isinstance(v, np.ndarray):
            values[f.name] = np.array([x, -2.0 * x, x / 3.0])
        elif isinstance(v, tuple):
            values[f.name] = ('speed', 'emf')
    values['mode'] = 'current'
    return dataclasses.replace(out, **values)


def expected_value(field: telemetry.Field, out: Output) -> object:
    """What a recorded message gives back for one field (a CSV cell before its text)."""
    value = output_row(0.0, out)[field.column]
    return value if field.kind != 'bool' else bool(value)


# ------------------------------------------------------------------------- the table itself
def test_every_field_is_an_output_attribute_and_every_output_attribute_is_placed() -> None:
    """Each field names an Output attribute (a vector component only of a vector); every
    Output attribute is a column, or one of the few that are not (named here)."""
    out = distinct_output()
    for field in WHEEL_FIELDS:
        value = getattr(out, field.output)
        assert (field.index is not None) == isinstance(value, np.ndarray), field
        assert (field.frame == 'body') == (field.index is not None), field
    names = {f.name for f in dataclasses.fields(Output)}
    assert names - {f.output for f in WHEEL_FIELDS} == NOT_COLUMNS


def test_columns_are_unique_and_every_topic_field_is_on_a_telemetry_topic() -> None:
    columns = [f.column for f in WHEEL_FIELDS]
    assert len(set(columns)) == len(columns)
    assert telemetry.COLUMNS == ('time', *columns)  # required first: the contract's order
    assert {f.topic for f in TOPIC_FIELDS} <= set(WHEEL_TELEMETRY)
    csv_only = [f.column for f in WHEEL_FIELDS if f.topic is None]
    assert csv_only == ['kinetic_energy', 'motor_work', 'friction_work']
    keys = {k for k, _ in status_values(distinct_output())}
    assert {f.path for f in TOPIC_FIELDS if f.topic == STATUS_TOPIC} <= keys


# ----------------------------------------------------------------- builders, encoders, nodes
def messages_of(out: Output, live: bool) -> telemetry.Messages:
    """One cycle of a wheel's telemetry under /rw1, built (objects) or as wheel_node sends it
    (CDR bytes from the encoders, read back with rclpy)."""
    builder = TelemetryMessages('body', 'wheel', '/rw1/wheel_node: wheel', '/rw1')
    stamp = 1_234_567_891
    if live:
        bags.quiet_message_support()  # lark's DeprecationWarning, an error under -W error
        assert builder.use_encoders(out) == []  # every encoder agrees with rclpy
        sent = builder.live(out, stamp)
        built = builder.build(out, stamp)
        assert all(isinstance(m, bytes) for m in sent.values())
        msgs = {t: deserialize_message(m, type(built[t])) for t, m in sent.items()}
    else:
        msgs = builder.build(out, stamp)
    assert list(msgs) == list(WHEEL_TELEMETRY)  # one message per topic, in the table's order
    return {f'/rw1/{t}': [(stamp, m)] for t, m in msgs.items()}


@pytest.mark.parametrize('live', [False, True], ids=['builders', 'cdr encoders'])
def test_messages_carry_every_field_where_the_table_says(live: bool) -> None:
    """The builders and the CDR encoders put each field at the table's topic and path: read
    back by the table (`wheel_columns`), every value is the Output attribute's."""
    out = distinct_output()
    columns = telemetry.wheel_columns(messages_of(out, live), '/rw1')
    assert set(columns) == {'time', 'stamp_ns', *(f.column for f in TOPIC_FIELDS)}
    for field in TOPIC_FIELDS:
        assert columns[field.column].tolist() == [expected_value(field, out)], field.column


def test_wheel_node_publishes_the_tables_topics_with_its_qos() -> None:
    assert {t: bags.rclpy_type_name(k) for t, k in wheel_node.TELEMETRY_TOPICS.items()} \
        == WHEEL_TELEMETRY
    qos, spec = wheel_node.TELEMETRY_QOS, telemetry.TELEMETRY_QOS
    assert (qos.depth, qos.history, qos.reliability) == (
        spec.depth, HistoryPolicy.KEEP_LAST, ReliabilityPolicy.RELIABLE)
    recorded = bags.TELEMETRY_QOS  # what a bag's metadata says the wheel offered
    assert recorded.depth == spec.depth and recorded.reliability.name == 'RELIABLE'


def test_the_command_and_clock_subscriptions_ask_the_tables_qos() -> None:
    """wheel_node's commands and every `/clock` reader: KEEP_LAST 10, best effort, volatile
    (they hear reliable publishers too), as doc/interface.md's command table says."""
    from rclpy.qos import DurabilityPolicy

    from rw_ros.nodes.conversions import qos_profile

    for spec in (telemetry.COMMAND_QOS, telemetry.CLOCK_QOS):
        qos = qos_profile(spec)
        assert (qos.depth, qos.history, qos.reliability, qos.durability) == (
            10, HistoryPolicy.KEEP_LAST, ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)
    assert wheel_node.COMMAND_QOS == qos_profile(telemetry.COMMAND_QOS)
    rows = {r[0].strip('`'): r[3] for r in doc_table('command topics: wheel_node')}
    assert set(rows) == set(telemetry.WHEEL_COMMANDS)
    assert set(rows.values()) == {f'best effort, depth {telemetry.COMMAND_QOS.depth}'}


# ------------------------------------------------------------------------------- old bags
def test_a_bag_written_by_the_old_status_name_rule_still_reads(tmp_path: Path) -> None:
    """Loop bags before issue 20 named the wheel status `/rw1/wheel_node` (no `: wheel`); the
    readers take either: wheel columns, the closed-loop columns, the status's node."""
    out = distinct_output()
    old = TelemetryMessages('body', 'wheel', '/rw1/wheel_node', '/rw1')  # the old rule
    records = [(f'/rw1/{t}', k * 10_000_000, m) for k in range(3)
               for t, m in old.build(out, k * 10_000_000).items()]
    bags.write_messages(tmp_path / 'old', records)
    bag = bags.open_bag(tmp_path / 'old')
    assert bag.messages['/rw1/status'][0][1].status[0].name == '/rw1/wheel_node'
    assert bag.wheels() == ['/rw1']
    columns = telemetry.wheel_columns(bag.messages, '/rw1')
    for field in TOPIC_FIELDS:
        assert columns[field.column].tolist() == [expected_value(field, out)] * 3, field.column
    assert telemetry.status_node('/rw1/wheel_node') == telemetry.status_node(
        '/rw1/wheel_node: wheel') == '/rw1/wheel_node'


def test_a_loop_csv_with_the_old_momentum_names_still_plots(tmp_path: Path) -> None:
    """`momentum_*` (before issue 20) reads as `total_momentum_inertial_*`."""
    from rw_ros.plots import plot

    names = list(closed_loop.loop_column_names(['/rw1']))
    old = [next((o for o, n in closed_loop.RENAMED.items() if n == c), c) for c in names]
    assert 'momentum_x' in old and 'total_momentum_inertial_x' in names
    path = tmp_path / 'old_loop.csv'
    rows = [','.join(old)] + [','.join(repr(0.1 * k + i) for i in range(len(old)))
                              for k in range(3)]
    path.write_text('\n'.join(rows) + '\n', encoding='utf-8')
    assert plot.is_loop_csv(path)
    written = plot.plot_input(path, tmp_path / 'old.png')
    assert [p.name for p in written] == ['old.png'] and written[0].stat().st_size > 0
    assert [closed_loop.current_name(c) for c in old] == names


# -------------------------------------------------------------------------- CSV or bag
@pytest.mark.parametrize('out, csv', [
    ('-', True), ('run.csv', True), ('run.CSV', True), ('a/b.Csv', True), ('run', False),
    ('run.csv.d', False), ('bag.mcap', False)])
def test_csv_or_bag_is_one_rule_and_ignores_case(out: str, csv: bool) -> None:
    assert is_csv_target(out) is csv


def test_a_directory_named_like_a_csv_is_a_bag(tmp_path: Path) -> None:
    (tmp_path / 'odd.csv').mkdir()
    assert not is_csv_target(tmp_path / 'odd.csv') and is_bag(tmp_path / 'odd.csv')
    assert is_bag('x/bag.MCAP') and is_bag('x/metadata.yaml') and not is_bag('run.csv')


# ------------------------------------------------------------------------------ the doc
def doc_table(marker: str) -> list[list[str]]:
    """The rows (cells, stripped) of the table after `<!-- marker -->` in doc/interface.md."""
    text = DOC.read_text(encoding='utf-8')
    tag = f'<!-- {marker} -->'
    assert text.count(tag) == 1, f'doc/interface.md: one {tag!r} expected'
    lines = text.split(tag, 1)[1].lstrip('\n').splitlines()
    rows = []
    for line in lines[2:]:
        if not line.startswith('|'):
            break
        rows.append([c.strip() for c in line.strip().strip('|').split('|')])
    return rows


def column_rows() -> list[list[str]]:
    """The first four cells of the doc's CSV table as the table gives them: one row per column
    or per vector (`x/y/z`), its unit, frame, and the topic and field that carry it."""
    rows = [['`time`', 's', '–', 'header `stamp`, from the first row']]
    for _, group in groupby(WHEEL_FIELDS, key=lambda f: f.group):
        f = next(group)
        vector = f.index is not None
        name = f'`{f.group}_x/y/z`' if vector else f'`{f.column}`'
        if f.topic is None:
            carried = 'CSV only'
        elif f.topic == STATUS_TOPIC:
            carried = f'`{f.topic}` key `{f.path}`'
        else:
            carried = f'`{f.topic}` `{f.path[:-2] + ".x/y/z" if vector else f.path}`'
        rows.append([name, f.unit or '–', f.frame or '–', carried])
    return rows


def test_the_docs_csv_table_is_the_tables() -> None:
    got = doc_table('csv columns: rw-ros simulate')
    assert [r[:4] for r in got] == column_rows()
    assert all(len(r) == 5 and (r[4] or r[0] == '`time`') for r in got)


def test_the_docs_telemetry_topics_are_the_tables() -> None:
    got = {r[0].strip('`'): r[1] for r in doc_table('telemetry topics: wheel_node')}
    assert got.pop('/diagnostics') == 'diagnostic_msgs/msg/DiagnosticArray'
    assert got == WHEEL_TELEMETRY
    text = DOC.read_text(encoding='utf-8')
    assert f'**reliable**, history depth {telemetry.TELEMETRY_QOS.depth}' in text


def loop_doc_names() -> list[str]:
    """The loop's body columns as the doc names them: `qx, qy, qz, qw`, vectors as `_x/y/z`."""
    names: list[str] = []
    for base, group in groupby(closed_loop.BODY_COLUMNS,
                               key=lambda c: 'q' if re.fullmatch('q[xyzw]', c)
                               else re.sub('_[xyz]$', '', c)):
        members = list(group)
        names.append(', '.join(members) if base == 'q' else
                     f'{base}_x/y/z' if len(members) == 3 else base)
    return names


def test_the_docs_loop_columns_are_the_tables() -> None:
    """The columns named in `rw-ros loop`'s section, in order, are BODY_COLUMNS, then
    per wheel WHEEL_COLUMNS."""
    section = DOC.read_text(encoding='utf-8').split('### rw-ros loop', 1)[1].split('###', 1)[0]
    text = ' '.join(section.split()).split('Columns: ', 1)[1].split(' (name: ', 1)[0]
    named = re.findall('`([^`]+)`', text)
    expected = loop_doc_names() + [f'<name>_{c}' for c in closed_loop.WHEEL_COLUMNS]
    assert [n for n in named if n in expected] == expected, named


# ------------------------------------------------------------------------------ the plots
def test_the_plots_draw_from_the_tables_columns_only() -> None:
    """Fig. 4 and the spectra from a mapping that holds just `COLUMNS`, the loop figure from
    one with just the loop's columns: a name the tables lack would be a KeyError here."""
    from rw_ros.plots.loop import loop_figure
    from rw_ros.plots.plot import (
        FIGURE_COLUMNS,
        SPECTRUM_COLUMNS,
        figure_from_columns,
        spectrum_figure,
    )

    t = np.arange(2048) * 1e-3
    wave = np.sin(2 * np.pi * 50.0 * t)
    wheel = {c: (t if c == 'time' else 100.0 + wave) for c in telemetry.COLUMNS}
    assert set(FIGURE_COLUMNS + SPECTRUM_COLUMNS) <= set(wheel)
    figure_from_columns(wheel)
    spectrum_figure(wheel)
    loop = {c: (t if c == 'time' else 1.0 + wave)
            for c in closed_loop.loop_column_names(['/rw1', '/rw2'])}
    fig = loop_figure(loop)
    assert [line.get_label() for line in fig.axes[2].get_lines()] == ['rw1', 'rw2']
