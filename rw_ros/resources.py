"""Find rw_ros's installed data (package.xml, config/, launch/): ament index, sys.prefix, source.

There is one copy of each data file, in the source tree's ``config/`` and ``launch/``; an install
copies it to ``<prefix>/share/rw_ros``. This module decides which copy a process reads, in this
order:

1. ``ament_index``: ``AMENT_PREFIX_PATH`` names a prefix whose ament index lists rw_ros (a colcon
   install, after ``source install/setup.bash``, or what ``ros2 run`` sees);
2. ``sys_prefix``: ``sys.prefix/share/rw_ros/package.xml`` exists (``pip install .`` puts data
   files there; an editable ``pip install -e .`` does not);
3. ``source``: the source tree this module was imported from (an editable install, or running
   from a checkout).

Everything is looked up at call time, so a change of ``AMENT_PREFIX_PATH`` takes effect at once.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Literal, NamedTuple

PACKAGE = 'rw_ros'

Origin = Literal['ament_index', 'sys_prefix', 'source']


class ShareLocation(NamedTuple):
    """Where rw_ros's data files are read from."""

    path: Path
    """Directory holding ``package.xml``, ``config/`` and ``launch/``."""
    origin: Origin
    """Which rule of the lookup order found it."""


def _from_ament_index() -> Path | None:
    """Return the share directory that the ament index gives, or None if it gives none."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    # Same rule as ament_index_python.get_package_share_directory, without requiring it to be
    # importable: the first prefix whose resource index has the package marker wins.
    for prefix in prefixes:
        marker = Path(prefix, 'share', 'ament_index', 'resource_index', 'packages', PACKAGE)
        if marker.is_file():
            return Path(prefix, 'share', PACKAGE)
    return None


def _from_sys_prefix() -> Path | None:
    """Return ``sys.prefix/share/rw_ros`` if a pip install put the data files there."""
    share = Path(sys.prefix, 'share', PACKAGE)
    return share if (share / 'package.xml').is_file() else None


def _from_source() -> Path | None:
    """Return the source tree's root if this module was imported from a checkout."""
    root = Path(__file__).resolve().parent.parent
    return root if (root / 'package.xml').is_file() else None


def share_location() -> ShareLocation:
    """Return where rw_ros's data files are, and which rule of the lookup order found them.

    Raises:
        FileNotFoundError: no rule found them (an install without its data files).

    """
    for origin, finder in (
        ('ament_index', _from_ament_index),
        ('sys_prefix', _from_sys_prefix),
        ('source', _from_source),
    ):
        path = finder()
        if path is not None:
            return ShareLocation(path, origin)
    raise FileNotFoundError(
        f'rw_ros data files not found: expected the ament index of AMENT_PREFIX_PATH='
        f"{os.environ.get('AMENT_PREFIX_PATH', '')!r} to list {PACKAGE}, or "
        f'{Path(sys.prefix, "share", PACKAGE, "package.xml")}, or a source checkout around '
        f'{Path(__file__).resolve().parent}'
    )


def share_dir() -> Path:
    """Return the directory holding rw_ros's ``package.xml``, ``config/`` and ``launch/``."""
    return share_location().path


def config_dir() -> Path:
    """Return the ``config`` directory of :func:`share_dir` (it may not exist yet)."""
    return share_dir() / 'config'


def config_names() -> list[str]:
    """Return every ``config/**/*.yaml`` of :func:`share_dir`, relative, sorted.

    Example: ``['closed_loop.yaml', 'presets/small.yaml', 'wheel.yaml']``.
    """
    root = config_dir()
    return sorted(p.relative_to(root).as_posix() for p in root.glob('**/*.yaml'))


def config_path(name: str) -> Path:
    """Return the path of config file ``name``, relative to ``config/`` (``'presets/a.yaml'``).

    ``.yaml`` is appended when ``name`` has no suffix, so ``config_path('wheel')`` is
    ``config_path('wheel.yaml')``.

    Raises:
        ValueError: ``name`` is absolute or leaves ``config/``.
        FileNotFoundError: there is no such file; the message lists the ones there are.

    """
    relative = Path(name)
    if not relative.suffix:
        relative = relative.with_suffix('.yaml')
    if relative.is_absolute() or '..' in relative.parts:
        raise ValueError(
            f'config name {name!r}: expected a path relative to config/, such as '
            f"'wheel.yaml' or 'presets/x.yaml'"
        )
    location = share_location()
    path = location.path / 'config' / relative
    if not path.is_file():
        available = ', '.join(config_names()) or 'none'
        raise FileNotFoundError(
            f'config file {name!r} not found: expected {path} (found by {location.origin}); '
            f'available: {available}'
        )
    return path
