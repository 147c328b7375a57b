"""What a path on the command line names: a CSV, or a bag (rosbag2 directory or MCAP file).

The one rule for every verb: ``--out`` of ``rw-ros simulate`` and ``rw-ros loop``
(`is_csv_target`) and the input of ``rw-ros plot`` (`is_bag`). File suffixes compare
case-insensitively, as the file systems users come from (``RUN.CSV`` is a CSV).
"""

from __future__ import annotations

from pathlib import Path

CSV_SUFFIX = '.csv'
STORAGE_SUFFIXES = ('.mcap', '.db3')
"""A bag's storage files (MCAP, SQLite 3): each names the bag around it."""


def is_csv_target(out: str | Path) -> bool:
    """Whether ``--out`` names a CSV (``-``, standard output, or a ``.csv`` file that is not a
    directory) rather than a new bag directory."""
    path = Path(out)
    return str(out) == '-' or (path.suffix.lower() == CSV_SUFFIX and not path.is_dir())


def is_bag(path: str | Path) -> bool:
    """Whether ``path`` looks like a rosbag2 directory or one of its files (not what it holds)."""
    path = Path(path)
    return path.is_dir() or path.suffix.lower() in (*STORAGE_SUFFIXES, '.yaml')
