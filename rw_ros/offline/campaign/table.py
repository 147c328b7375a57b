"""A campaign's table on disk: Parquet parts written as runs finish, one table at the end.

DIR holds `campaign.yaml` (the campaign file as run, its base params and the duration, which a
resume checks), `base_params.yaml` (the base params file, which a rerun loads),
`parts/part-NNNNNN.parquet` (one per batch of finished runs, written at once, so a killed
campaign keeps every run that had finished) and, once the campaign is done or stopped,
`campaign.parquet` (every row, by run id; the parts are then removed). pyarrow's own types: float
columns float64, the drawn strings (a failed wheel's name, a choice of words) string, flags bool.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

TABLE = 'campaign.parquet'
PARTS = 'parts'
SPEC = 'campaign.yaml'
BASE_PARAMS = 'base_params.yaml'


def schema_of(row: dict[str, Any]) -> pa.Schema:
    """The table's schema from one row: its columns in order, typed by their Python values."""
    def kind(value: Any) -> pa.DataType:
        if isinstance(value, bool):
            return pa.bool_()
        if isinstance(value, int):
            return pa.int64()
        if isinstance(value, str):
            return pa.string()
        return pa.float64()

    return pa.schema([(name, kind(value)) for name, value in row.items()])


def write_part(out_dir: Path, rows: Sequence[dict[str, Any]], schema: pa.Schema) -> Path:
    """Write finished rows as one part (named by its first run id), atomically; its path."""
    parts = out_dir / PARTS
    parts.mkdir(parents=True, exist_ok=True)
    first = min(r['run_id'] for r in rows)
    path = parts / f'part-{first:06d}.parquet'
    tmp = path.with_suffix('.tmp')
    pq.write_table(_table(rows, schema), tmp)
    tmp.replace(path)  # a part is whole or absent, whenever the campaign is stopped
    return path


def _table(rows: Iterable[dict[str, Any]], schema: pa.Schema) -> pa.Table:
    rows = list(rows)
    return pa.table({f.name: pa.array([r.get(f.name) for r in rows], type=f.type)
                     for f in schema}, schema=schema)


def read_rows(out_dir: Path) -> pa.Table | None:
    """Every row written so far (the table and the parts), by run id; None if there is none."""
    tables = [pq.read_table(p) for p in _files(out_dir)]
    if not tables:
        return None
    table = pa.concat_tables(tables, promote_options='default')
    return table.sort_by('run_id')


def row_of(out_dir: Path, run_id: int) -> dict[str, Any] | None:
    """Run `run_id`'s row of DIR's table or parts (column -> value); None if it has not run."""
    table = read_rows(out_dir)
    if table is None:
        return None
    rows = table.filter(pc.equal(table['run_id'], run_id)).to_pylist()
    return rows[0] if rows else None


def _files(out_dir: Path) -> list[Path]:
    found = sorted(p for p in (out_dir / PARTS).glob('part-*.parquet') if p.is_file()) \
        if (out_dir / PARTS).is_dir() else []  # is_file: a FIFO there is not waited on
    return ([out_dir / TABLE] if (out_dir / TABLE).is_file() else []) + found


def finished_ids(out_dir: Path) -> set[int]:
    """The run ids already in DIR's table or parts."""
    return {int(i) for p in _files(out_dir) for i in pq.read_table(p, columns=['run_id'])
            .column('run_id').to_pylist()}


def combine(out_dir: Path) -> pa.Table | None:
    """Write every row into `campaign.parquet` (by run id, one row per run) and remove the
    parts; the table (None if no run finished)."""
    table = read_rows(out_dir)
    if table is None:
        return None
    tmp = out_dir / f'{TABLE}.tmp'
    pq.write_table(table, tmp)
    tmp.replace(out_dir / TABLE)
    for part in sorted((out_dir / PARTS).glob('part-*.*')):  # a killed write's .tmp too
        part.unlink()
    if (out_dir / PARTS).is_dir() and not any((out_dir / PARTS).iterdir()):
        (out_dir / PARTS).rmdir()
    return table
