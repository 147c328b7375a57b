"""The loader against hostile params files: each refused in one line naming the file (issue 14)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rw_ros.params.errors import ParamsFileError
from rw_ros.params.loader import MAX_DEPTH, MAX_FILE_BYTES, parse_value, read_params_file

HEAD = b'/**:\n  ros__parameters:\n'

# name: (file bytes, text the message holds)
FILES = {
    'latin1': (HEAD + '    frame_id: caf\xe9\n'.encode('latin-1'), 'not UTF-8 text (byte 0xe9'),
    'random_bytes': (bytes(range(256)) * 8, 'not UTF-8'),
    'nested_flow': (HEAD + b'    x: ' + b'[' * 3000 + b']' * 3000 + b'\n', 'nested deeper'),
    'nested_block': (HEAD + b''.join(b'  ' * (i + 2) + b'k%d:\n' % i for i in range(60))
                     + b'  ' * 62 + b'x: 1.0\n', 'nested deeper'),
    'too_big_and_not_yaml': (b'[' * (MAX_FILE_BYTES + 1), f'limit of {MAX_FILE_BYTES} bytes'),
    'anchor': (HEAD + b'    a: &a [1.0]\n', 'anchor &a refused'),
    'alias_bomb': (HEAD + b'    a: &a [1.0, 1.0]\n    b: &b [*a, *a, *a]\n    c: [*b, *b, *b]\n',
                   'anchor &a refused'),
    'merge_key': (HEAD + b'    <<: *a\n', 'alias *a refused'),
    'duplicate_key': (HEAD + b'    frame_id: a\n    frame_id: b\n',
                      "key 'frame_id' given twice in one mapping (first at line 3)"),
    'duplicate_nested_key': (HEAD + b'    wheel: {inertia: 0.1, inertia: 0.2}\n',
                             "key 'inertia' given twice"),
    'complex_key': (HEAD + b'    ? [a, b]\n    : 1.0\n', 'not a plain value'),
    'two_documents': (HEAD + b'    a: 1.0\n---\nb: 2\n', 'expected a single document'),
}


@pytest.mark.parametrize('name', sorted(FILES))
def test_hostile_file_refused_in_one_line(tmp_path: Path, name: str) -> None:
    content, text = FILES[name]
    path = tmp_path / f'{name}.yaml'
    path.write_bytes(content)
    with pytest.raises(ParamsFileError) as info:
        read_params_file(path)
    message = str(info.value)
    assert '\n' not in message
    assert message.startswith(str(path)) and text in message, message


def test_nesting_within_the_limit_is_read(tmp_path: Path) -> None:
    depth = MAX_DEPTH - 4  # the document, the section, ros__parameters and the value's list
    path = tmp_path / 'deep.yaml'
    path.write_bytes(HEAD + b'    x: ' + b'[' * depth + b']' * depth + b'\n')
    assert 'x' in read_params_file(path)


def test_a_file_just_at_the_size_limit_is_read(tmp_path: Path) -> None:
    body = HEAD + b'    frame_id: body\n'
    path = tmp_path / 'padded.yaml'
    path.write_bytes(body + b'#' * (MAX_FILE_BYTES - len(body) - 1) + b'\n')
    assert read_params_file(path) == {'frame_id': 'body'}


@pytest.mark.parametrize(('text', 'value'), [('0.5', 0.5), ('1e-6', 1e-6), ('abc', 'abc'),
                                             ('[1.0, 2.0]', [1.0, 2.0]), ('true', True),
                                             ('7', 7)])
def test_override_values_read_as_rcl_reads_them(text: str, value: object) -> None:
    assert parse_value(text) == value


def test_an_override_with_an_alias_is_refused() -> None:
    with pytest.raises(ParamsFileError, match='-p: not valid YAML'):
        parse_value('*a')
