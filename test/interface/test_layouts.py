"""The saved Foxglove layouts (config/foxglove/): valid JSON, every topic they name in the
interface table (or the output of one of their own scripts, whose inputs are), every field a
Plot reads in its message's type, every series timed by `headerStamp` on a message with a
header, and the speed limit they draw the one of the params file they are for.

Foxglove's Plot (getDatumsForMessagePathItem in its open-source code, and Lichtblick's) times a
`headerStamp` series by the message's `header.stamp` ({sec, nsec}: Foxglove reads every ROS 2
time as sec/nsec, not nanosec) and draws nothing for a message without one, a user script's
output included: so each script returns its input's header and declares it in its type."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
from rosbags.interfaces import Nodetype

from rw_ros.files.bags import typestore
from rw_ros.interface.closed_loop import (
    INERTIAL_FRAME,
    POSE_TOPIC,
    loop_topic_types,
    loop_topics,
)
from rw_ros.params.loader import read_params_file

REPO = Path(__file__).resolve().parents[2]
LAYOUTS = REPO / 'config' / 'foxglove'
CLOSED_LOOP = REPO / 'config' / 'closed_loop.yaml'
_TOPIC = re.compile(r'^(/[A-Za-z_][\w/]*)')


def _strings(value: Any, key: str = '') -> list[tuple[str, str]]:
    """(key, string) of every string in a JSON document, scripts' source left out."""
    if isinstance(value, dict):
        return [s for k, v in value.items() if k != 'sourceCode' for s in _strings(v, k)]
    if isinstance(value, list):
        return [s for v in value for s in _strings(v, key)]
    return [(key, value)] if isinstance(value, str) else []


def named_topics(layout: dict[str, Any]) -> set[str]:
    """The topics the panels read: message paths (`/rw1/joint_states.velocity[0]`), topic
    settings (`topicToRender`) and the topics a 3D panel draws (the keys of its `topics`)."""
    drawn = {t for k, c in layout['configById'].items() if k.startswith('3D!')
             for t in c.get('topics', {})}
    return drawn | {m.group(1) for k, s in _strings(layout['configById'])
                    if k in ('value', 'topicToRender') and (m := _TOPIC.match(s))}


def scripts(layout: dict[str, Any]) -> list[tuple[list[str], str, str]]:
    """(inputs, output, source) of each user script of the layout."""
    out = []
    for node in layout.get('userNodes', {}).values():
        source = node['sourceCode']
        inputs = re.search(r'export const inputs = \[(.*?)\];', source, re.S).group(1)
        output = re.search(r'export const output = "(.*?)";', source).group(1)
        out.append((re.findall(r'"(.*?)"', inputs), output, source))
    return out


def _type_fields(source: str) -> dict[str, dict[str, str]]:
    """The object types a script declares (`type X = { a: T; ... };`): name -> field -> type."""
    return {name: {k: v.strip() for k, v in re.findall(r'(\w+): ([^;,\n]+)', body)}
            for name, body in re.findall(r'^type (\w+) = \{(.*?)\};', source, re.S | re.M)}


def _ros_fields(store: Any, msgtype: str, fields: list[str]) -> str | None:
    """The type (rosbags' name, '' for a base type) that `fields` lead to in `msgtype`, or
    None where one of them is not there."""
    for name in fields:
        defs = dict(store.fielddefs.get(msgtype, ((), ()))[1])
        if name not in defs:
            return None
        kind, rest = defs[name]
        if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            kind, rest = rest[0]
        msgtype = rest if kind == Nodetype.NAME else ''
    return msgtype


def _has_header(store: Any, msgtype: str) -> bool:
    """Whether a ROS 2 type has the std_msgs/Header `header` a headerStamp series needs."""
    return _ros_fields(store, msgtype, ['header']) == 'std_msgs/msg/Header'


def _script_has_header(source: str) -> bool:
    """Whether a script's Output declares `header: {stamp: {sec, nsec}, ...}` and returns one
    taken from its input (`header: <input>.header`)."""
    types = _type_fields(source)
    header = types.get(types.get('Output', {}).get('header', ''), {})
    stamp = types.get(header.get('stamp', ''), {})
    return stamp == {'sec': 'number', 'nsec': 'number'} and bool(
        re.search(r'\bheader: \w+(\.\w+)*\.header\b', source))


def plot_faults(layout: dict[str, Any], table: dict[str, str]) -> list[str]:
    """What a Plot of the layout would not draw: a field its message type (a ROS 2 type of
    `table`, or a script's Output) does not have, or a headerStamp series on a message with no
    header (a script's inputs must have one too, as it returns theirs)."""
    store, faults = typestore(), []
    outputs = {out: (inputs, source) for inputs, out, source in scripts(layout)}
    for key, config in layout['configById'].items():
        if not key.startswith('Plot!'):
            continue
        for path in [*config['paths'], *([config['xAxisPath']] if 'xAxisPath' in config else [])]:
            value, stamped = path['value'], path.get('timestampMethod') == 'headerStamp'
            topic = _TOPIC.match(value).group(1)
            fields = re.findall(r'\.(\w+)', re.sub(r'\[[^\]]*\]', '', value[len(topic):]))
            if topic in outputs:
                inputs, source = outputs[topic]
                declared = _type_fields(source).get('Output', {})
                if not fields or fields[0] not in declared:
                    faults.append(f'{key}: {value}: no such field in the script\'s Output')
                if stamped and not (_script_has_header(source) and all(
                        _has_header(store, table.get(t, '')) for t in inputs)):
                    faults.append(f'{key}: {value}: headerStamp, but the script has no header')
            elif _ros_fields(store, table.get(topic, ''), fields) is None:
                faults.append(f'{key}: {value}: no such field in {table.get(topic)}')
            elif stamped and not _has_header(store, table[topic]):
                faults.append(f'{key}: {value}: headerStamp, but {table[topic]} has no header')
    return faults


def loop_wheels() -> list[str]:
    return read_params_file(CLOSED_LOOP, '/spacecraft_node')['wheels']


def test_the_check_finds_a_topic_outside_the_table() -> None:
    layout = {'configById': {'Plot!a': {'paths': [{'value': '/rw9/joint_states.velocity[0]'}]},
                             'D!b': {'topicToRender': '/diagnostics'}}}
    assert named_topics(layout) == {'/rw9/joint_states', '/diagnostics'}
    assert not named_topics(layout) <= loop_topics(loop_wheels())


@pytest.mark.parametrize('name', ['closed_loop.json', 'wheel.json'])
def test_every_topic_of_a_layout_is_in_the_interface_table(name: str) -> None:
    layout = json.loads((LAYOUTS / name).read_text(encoding='utf-8'))
    assert {'configById', 'layout'} <= set(layout)
    table = loop_topics(loop_wheels())
    outputs = set()
    for inputs, output, _ in scripts(layout):
        assert set(inputs) <= table, (name, inputs)
        assert output.startswith('/studio_script/')  # Foxglove's namespace for script outputs
        outputs.add(output)
    topics = named_topics(layout)
    assert topics and topics <= table | outputs, sorted(topics - table - outputs)
    panels = set(re.findall(r'"([A-Za-z0-9]+![\w-]+)"', json.dumps(layout['layout'])))
    assert panels == set(layout['configById'])  # each panel configured is laid out, and back


@pytest.mark.parametrize('name', ['closed_loop.json', 'wheel.json'])
def test_every_plot_series_has_its_fields_and_its_header(name: str) -> None:
    layout = json.loads((LAYOUTS / name).read_text(encoding='utf-8'))
    assert plot_faults(layout, loop_topic_types(loop_wheels())) == []
    for _, _, source in scripts(layout):
        assert 'nanosec' not in source  # Foxglove hands a script ROS 2 times as {sec, nsec}


def test_the_check_finds_series_a_plot_would_not_draw() -> None:
    """A script returning no header (as the layouts did before), a ROS type without one, a
    field that is not there: each is named."""
    no_header = (
        'export const inputs = ["/attitude_error"];\n'
        'export const output = "/studio_script/e";\n'
        'type Output = { error_deg: number };\n'
        'export default function script(event: Input<"/attitude_error">): Output {\n'
        '  return { error_deg: event.message.vector.x };\n}\n')
    with_header = no_header.replace(
        'type Output = { error_deg: number };', 'type Time = { sec: number; nsec: number };\n'
        'type Header = { stamp: Time; frame_id: string };\n'
        'type Output = { header: Header; error_deg: number };').replace(
        'return { error_deg', 'return { header: event.message.header, error_deg')
    stamped = [{'value': v, 'timestampMethod': 'headerStamp'} for v in (
        '/studio_script/e.error_deg', '/clock.clock.sec', '/imu.angular_velocity.w')]
    layout = {'configById': {'Plot!a': {'paths': stamped}},
              'userNodes': {'e': {'sourceCode': no_header}}}
    table = loop_topic_types(loop_wheels())
    assert [f.split(': ')[1] for f in plot_faults(layout, table)] == [
        '/studio_script/e.error_deg', '/clock.clock.sec', '/imu.angular_velocity.w']
    layout['userNodes']['e']['sourceCode'] = with_header
    layout['configById']['Plot!a']['paths'] = stamped[:1]
    assert plot_faults(layout, table) == []
    table['/attitude_error'] = 'std_msgs/msg/Float64'  # an input without a header
    assert len(plot_faults(layout, table)) == 1


def test_the_3d_panel_draws_the_pose_in_the_frame_it_follows() -> None:
    """A bag opened in Foxglove has no `/tf`: the 3D panel shows the body by `pose` alone
    (Foxglove's Poses extension: `topics` settings, hidden unless `visible`, drawn as `axis`
    or `arrow`), in the frame the panel follows, the pose's own frame_id."""
    layout = json.loads((LAYOUTS / 'closed_loop.json').read_text(encoding='utf-8'))
    (panel,) = [c for k, c in layout['configById'].items() if k.startswith('3D!')]
    pose = f'/{POSE_TOPIC}'
    assert loop_topic_types(loop_wheels())[pose] == 'geometry_msgs/msg/PoseStamped'
    settings = panel['topics'][pose]
    assert settings['visible'] is True and settings['type'] in ('axis', 'arrow')
    assert panel['followTf'] == INERTIAL_FRAME
    assert pose in named_topics(layout)


def test_the_speed_limit_drawn_is_the_params_files() -> None:
    layout = json.loads((LAYOUTS / 'closed_loop.json').read_text(encoding='utf-8'))
    (source,) = [s for _, out, s in scripts(layout) if out.endswith('wheel_speed_limit')]
    drawn = float(re.search(r'MAX_SPEED_RAD_S = ([\d.]+);', source).group(1))
    assert drawn == read_params_file(CLOSED_LOOP, '/rw1/wheel_node')['wheel.max_speed']
