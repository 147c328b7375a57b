"""The one rule for every file rw_ros is handed to read (a params file, a scenario, a profile, a
campaign file, a CSV to plot, a bag's MCAP file): it must be a regular file.

A FIFO that no one writes (or a device, or a directory) is refused at once, in one line naming the
file, instead of hanging the reader for ever: the file is opened without blocking and checked with
`fstat` before any read. The refusal is raised as the caller's own error class (`error`), so each
reader keeps the one-line errors its callers already catch. This module lives in the params layer
so that the pure core (`rw_ros/model/`, which reads scenario files) may use it too: it imports the
standard library only.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import BinaryIO

NOT_REGULAR = ('not a regular file (a FIFO, a device or a directory): it is read whole, never '
               'waited on')
"""What a refusal of a file that is not a regular file says after the file's name."""


def _name(path: str | Path, what: str, name: str | None) -> str:
    return f'{what} {str(path)!r}' if name is None else name


def open_regular(path: str | Path, what: str, error: type[Exception],
                 name: str | None = None) -> BinaryIO:
    """Open a regular file to read (binary); raise `error` in one line naming `what` and the
    file if it cannot be opened or is not a regular file (never blocks on a FIFO).

    `name`: how a refusal names the file (default `WHAT 'PATH'`); `cannot read WHAT 'PATH'`
    names it so always.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise error(f'cannot read {what} {str(path)!r}: {exc.strerror}') from None
    name = _name(path, what, name)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise error(f'{name}: {NOT_REGULAR}')
        os.set_blocking(fd, True)
        return os.fdopen(fd, 'rb')
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path: str | Path, what: str, error: type[Exception],
               max_bytes: int | None = None, name: str | None = None) -> bytes:
    """A regular file's bytes (see `open_regular`); refused as `error` if it cannot be read or
    holds more than `max_bytes` (checked by its size before reading, None: no limit)."""
    with open_regular(path, what, error, name) as f:
        try:
            size = os.fstat(f.fileno()).st_size
            if max_bytes is None:
                return f.read()
            data = f.read(max_bytes + 1) if size <= max_bytes else b''
        except OSError as exc:
            raise error(f'cannot read {what} {str(path)!r}: {exc.strerror}') from None
    name = _name(path, what, name)
    if size > max_bytes or len(data) > max_bytes:
        raise error(f'{name}: {max(size, len(data))} bytes or more, over the limit of '
                    f'{max_bytes} bytes for a {what}')
    return data


def read_text(path: str | Path, what: str, error: type[Exception],
              max_bytes: int | None = None, name: str | None = None) -> str:
    """A regular file's UTF-8 text (see `read_bytes`); refused as `error` if it is not UTF-8."""
    data = read_bytes(path, what, error, max_bytes, name)
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise error(f'{_name(path, what, name)}: not UTF-8 text (byte 0x{data[exc.start]:02x} at '
                    f'offset {exc.start})') from None
