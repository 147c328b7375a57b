"""Config lookup (rw_ros.resources): ament index, then sys.prefix, then the source tree."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import rw_ros
from rw_ros import resources

SOURCE_ROOT = Path(rw_ros.__file__).resolve().parent.parent


def source_config_names() -> list[str]:
    """Return every config/**/*.yaml of the source tree, relative, sorted."""
    root = SOURCE_ROOT / 'config'
    return sorted(p.relative_to(root).as_posix() for p in root.glob('**/*.yaml'))


def make_ament_prefix(prefix: Path, configs: dict[str, str]) -> Path:
    """Lay out an install prefix as colcon does: index marker, package.xml, config files."""
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'rw_ros'
    marker.parent.mkdir(parents=True)
    marker.touch()
    share = prefix / 'share' / 'rw_ros'
    share.mkdir(parents=True)
    (share / 'package.xml').write_text('<package format="3"/>\n')
    for name, text in configs.items():
        (share / 'config' / name).parent.mkdir(parents=True, exist_ok=True)
        (share / 'config' / name).write_text(text)
    return share


@pytest.fixture()
def no_install(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """Remove both installed locations: no AMENT_PREFIX_PATH, and an empty sys.prefix."""
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    empty_prefix = tmp_path / 'empty_prefix'
    empty_prefix.mkdir()
    monkeypatch.setattr(sys, 'prefix', str(empty_prefix))
    return empty_prefix


def test_ament_index_comes_first(
    no_install: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # Data under sys.prefix too, to show that the ament index wins over it.
    make_ament_prefix(no_install, {'wheel.yaml': 'sys_prefix\n'})
    configs = {'wheel.yaml': 'ament\n', 'presets/a.yaml': ''}
    share = make_ament_prefix(tmp_path / 'install', configs)
    without_rw_ros = tmp_path / 'other_prefix'
    without_rw_ros.mkdir()
    monkeypatch.setenv(
        'AMENT_PREFIX_PATH', os.pathsep.join([str(without_rw_ros), str(tmp_path / 'install')])
    )

    assert resources.share_location() == (share, 'ament_index')
    assert resources.config_path('wheel.yaml').read_text() == 'ament\n'
    assert resources.config_path('presets/a.yaml') == share / 'config' / 'presets' / 'a.yaml'
    assert resources.config_names() == ['presets/a.yaml', 'wheel.yaml']


def test_ament_index_agrees_with_ament_index_python(
    no_install: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from ament_index_python.packages import get_package_share_directory

    share = make_ament_prefix(tmp_path / 'install', {})
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path / 'install'))

    assert Path(get_package_share_directory('rw_ros')) == resources.share_dir() == share


def test_sys_prefix_when_no_ament_index_lists_rw_ros(
    no_install: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    share = make_ament_prefix(no_install, {'wheel.yaml': 'sys_prefix\n'})
    without_rw_ros = tmp_path / 'other_prefix'
    without_rw_ros.mkdir()
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(without_rw_ros))

    assert resources.share_location() == (share, 'sys_prefix')
    assert resources.config_path('wheel').read_text() == 'sys_prefix\n'


def test_source_tree_when_nothing_is_installed(no_install: Path) -> None:
    assert resources.share_location() == (SOURCE_ROOT, 'source')
    assert resources.config_dir() == SOURCE_ROOT / 'config'
    assert resources.config_names() == source_config_names()
    for name in source_config_names():
        assert resources.config_path(name) == SOURCE_ROOT / 'config' / name


def test_missing_config_names_what_exists(
    no_install: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    make_ament_prefix(tmp_path / 'install', {'wheel.yaml': ''})
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path / 'install'))

    with pytest.raises(FileNotFoundError, match=r"'nope.yaml' not found.*available: wheel.yaml"):
        resources.config_path('nope.yaml')


@pytest.mark.parametrize('name', ['../package.xml', '/etc/passwd', 'presets/../../setup.py'])
def test_config_name_must_stay_inside_config(name: str) -> None:
    with pytest.raises(ValueError, match='relative to config/'):
        resources.config_path(name)


def test_pip_install_puts_data_under_sys_prefix(package_copy, tmp_path: Path) -> None:
    """A real (non-editable) pip install into a fresh venv reads its configs from sys.prefix."""
    source = package_copy(tmp_path / 'src')
    wheels = tmp_path / 'wheels'
    subprocess.run(
        [sys.executable, '-m', 'pip', 'wheel', '-q', '--no-deps', '--no-build-isolation',
         '-w', str(wheels), str(source)],
        check=True, capture_output=True, text=True, timeout=180,
    )
    (wheel,) = wheels.glob('rw_ros-*.whl')
    venv = tmp_path / 'venv'
    subprocess.run([sys.executable, '-m', 'venv', '--without-pip', str(venv)], check=True,
                   timeout=60)
    subprocess.run(
        [sys.executable, '-m', 'pip', '--python', str(venv / 'bin' / 'python'), 'install', '-q',
         '--no-deps', '--no-index', str(wheel)],
        check=True, capture_output=True, text=True, timeout=180,
    )
    probe = textwrap.dedent("""
        import json, sys
        import rw_ros
        from rw_ros import resources
        location = resources.share_location()
        print(json.dumps({
            'module': rw_ros.__file__,
            'prefix': sys.prefix,
            'origin': location.origin,
            'path': str(location.path),
            'configs': {n: str(resources.config_path(n)) for n in resources.config_names()},
        }))
    """)
    env = {k: v for k, v in os.environ.items() if k not in ('AMENT_PREFIX_PATH', 'PYTHONPATH')}
    result = subprocess.run(
        [str(venv / 'bin' / 'python'), '-c', probe],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)

    assert Path(found['module']).is_relative_to(venv)
    assert found['origin'] == 'sys_prefix'
    share = Path(found['prefix']) / 'share' / 'rw_ros'
    assert Path(found['path']) == share
    assert (share / 'package.xml').is_file()
    assert sorted(found['configs']) == source_config_names()
    for name, path in found['configs'].items():
        assert Path(path) == share / 'config' / name
        assert Path(path).read_bytes() == (SOURCE_ROOT / 'config' / name).read_bytes()
