"""
A sweep's table on disk: Parquet part files while it runs, one file when it is done.

While a sweep runs, finished rows are written every second or so as small
Parquet files into TABLE.parquet.parts/ (each written under a temporary
name and renamed, so a file there is always whole); a Ctrl-C, a crash or a
kill loses at most the rows of the last second. When every row is there,
they are written in spec order (design, then drive) to TABLE.parquet and the
parts are removed. Rerunning the same spec reads the rows already in the
table and in the parts (by their key: what they were computed from) and
computes only the others. No ROS imports.
"""

from dataclasses import dataclass
import glob
import os
import shutil
import time

import pyarrow as pa
import pyarrow.parquet as pq


#: Longest time finished rows wait in memory, s (DRIVETRAIN_SIM_SWEEP_FLUSH overrides
#: it); and most rows a part file holds.
FLUSH_SECONDS = 1.0
FLUSH_ROWS = 512


def flush_seconds():
    """Return the flush period: DRIVETRAIN_SIM_SWEEP_FLUSH (s, > 0) if set, else FLUSH_SECONDS."""
    text = os.environ.get('DRIVETRAIN_SIM_SWEEP_FLUSH', '')
    try:
        value = float(text)
    except ValueError:
        return FLUSH_SECONDS
    return value if value > 0 else FLUSH_SECONDS


def schema(spec):
    """Arrow schema of a spec's rows: key, design, axes, drive, hash, metrics, kernel, error."""
    def axis_type(name):
        default = spec.parameter(name).default
        return pa.bool_() if isinstance(default, bool) else (
            pa.string() if isinstance(default, str) else pa.float64())
    return pa.schema([('key', pa.string()), ('design', pa.int64())]
                     + [(name, axis_type(name)) for name in spec.axes]
                     + [('drive', pa.string()), ('drive_sha256', pa.string())]
                     + [(name, pa.float64()) for name in spec.metrics]
                     + [('kernel', pa.string()), ('wall_time_s', pa.float64()),
                        ('error', pa.string())])


def parts_dir(out):
    """Folder of a table's part files."""
    return f'{out}.parts'


def _read(path, wanted):
    """Rows of one Parquet file in the wanted schema, or [] if it is not one of ours."""
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException):
        return []
    if not set(wanted.names) <= set(table.column_names):
        return []
    try:
        return table.select(wanted.names).cast(wanted).to_pylist()
    except (pa.ArrowException, ValueError):
        return []


def check_out(out):
    """Refuse to overwrite a file at `out` that is not a sweep table (ValueError, one line)."""
    if os.path.isdir(out):
        raise ValueError(f'--out {out} is a folder: give a file name, e.g. sweep.parquet')
    if not os.path.exists(out):
        return
    try:
        names = pq.read_schema(out).names
    except (OSError, pa.ArrowException):
        names = []
    if not {'key', 'design', 'drive', 'drive_sha256', 'error'} <= set(names):
        raise ValueError(f'--out {out} exists and is not a sweep table: give --force to '
                         'replace it, or another name')


def kept_keys(out, keys):
    """Return the keys among `keys` with a row on disk (the key columns alone: fast)."""
    found = set()
    paths = ([out] if os.path.isfile(out) else []) + sorted(
        glob.glob(os.path.join(parts_dir(out), 'part-*.parquet')))
    for path in paths:
        try:
            found.update(pq.read_table(path, columns=['key']).column('key').to_pylist())
        except (OSError, pa.ArrowException, KeyError):
            continue
    return found & set(keys)


def foreign_rows(out, keys):
    """Return how many rows of the table at `out` are not among `keys` (another spec's)."""
    if not os.path.isfile(out):
        return 0
    try:
        found = pq.read_table(out, columns=['key']).column('key').to_pylist()
    except (OSError, pa.ArrowException, KeyError):
        return 0
    return sum(1 for key in found if key not in keys)


def discard(out):
    """Remove the table at `out` and its part files (sweep --force: start afresh)."""
    if os.path.lexists(out) and not os.path.isdir(out):
        os.remove(out)
    shutil.rmtree(parts_dir(out), ignore_errors=True)


def existing_rows(out, wanted, keys):
    """Rows already computed for this spec ({key: row}): in the table and in its parts."""
    found = {}
    paths = ([out] if os.path.exists(out) else []) + sorted(
        glob.glob(os.path.join(parts_dir(out), 'part-*.parquet')))
    for path in paths:
        for row in _read(path, wanted):
            if row['key'] in keys:
                found.setdefault(row['key'], row)
    return found


class PartWriter:
    """Write finished rows to part files, at most a flush period after they finish."""

    def __init__(self, out, wanted):
        """Write parts of `out` in the schema `wanted`."""
        self.folder = parts_dir(out)
        self.schema = wanted
        self.pending = []
        self.written = 0
        self._last = time.monotonic()
        self._period = flush_seconds()
        self._prefix = f'part-{time.time_ns()}-{os.getpid()}'
        self._count = 0

    def add(self, row):
        """Take one finished row; write the pending ones if they are due."""
        self.pending.append(row)
        if len(self.pending) >= FLUSH_ROWS or time.monotonic() - self._last >= self._period:
            self.flush()

    def flush(self):
        """Write the pending rows as one part file (whole, or not there at all)."""
        self._last = time.monotonic()
        if not self.pending:
            return
        os.makedirs(self.folder, exist_ok=True)
        name = os.path.join(self.folder, f'{self._prefix}-{self._count:05d}')
        table = pa.Table.from_pylist(self.pending, schema=self.schema)
        pq.write_table(table, name + '.tmp')
        os.replace(name + '.tmp', name + '.parquet')
        self._count += 1
        self.written += len(self.pending)
        self.pending = []


@dataclass(frozen=True)
class Written:
    """The finished table: its path and row count."""

    path: str
    rows: int


def finish(out, rows, wanted):
    """Write all rows (in the order given) to `out` and remove the part files."""
    folder = os.path.dirname(os.path.abspath(out))
    os.makedirs(folder, exist_ok=True)
    tmp = f'{out}.tmp'
    pq.write_table(pa.Table.from_pylist(rows, schema=wanted), tmp)
    os.replace(tmp, out)
    shutil.rmtree(parts_dir(out), ignore_errors=True)
    return Written(out, len(rows))
