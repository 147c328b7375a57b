"""The saved Foxglove layouts (config/foxglove/): valid JSON, every topic they name in the
interface table (or the output of one of their own scripts, whose inputs are), and the speed
limit they draw the one of the params file they are for."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from rw_ros.interface.closed_loop import loop_topics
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
    """The topics the panels read: message paths (`/rw1/joint_states.velocity[0]`) and topic
    settings (`topicToRender`)."""
    return {m.group(1) for k, s in _strings(layout['configById'])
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


def test_the_speed_limit_drawn_is_the_params_files() -> None:
    layout = json.loads((LAYOUTS / 'closed_loop.json').read_text(encoding='utf-8'))
    (source,) = [s for _, out, s in scripts(layout) if out.endswith('wheel_speed_limit')]
    drawn = float(re.search(r'MAX_SPEED_RAD_S = ([\d.]+);', source).group(1))
    assert drawn == read_params_file(CLOSED_LOOP, '/rw1/wheel_node')['wheel.max_speed']
