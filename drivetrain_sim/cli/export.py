"""
`drivetrain-sim export REC.mcap --csv OUT.csv / --parquet OUT.parquet`: a run as a table.

A recording of the paper's car gives run_table.table's columns; one of a
described drivetrain (model.description) run_table.chain_table's, by element name.
"""

import csv
import os

from . import _output


def add_arguments(parser):
    """Add export's arguments to its subparser."""
    parser.add_argument('file', help='a recording (.mcap) of drivetrain_node or simulate')
    parser.add_argument('--csv', metavar='OUT.csv', help='write a CSV file (a header row of '
                                                         'column names with units)')
    parser.add_argument('--parquet', metavar='OUT.parquet',
                        help='write a Parquet file (float64 columns; units in its metadata)')
    parser.add_argument('--namespace', help="the run's namespace (default: the only one)")
    _output.add_force(parser, 'OUT.csv and OUT.parquet')


def write_csv(table, path):
    """Write the table as CSV; floats as repr, so they read back bit for bit."""
    names = list(table.columns)
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(names)
        for row in zip(*(table.columns[n].tolist() for n in names)):
            writer.writerow([repr(v) for v in row])


def write_parquet(table, path):
    """Write the table as Parquet with pyarrow; the units go into the schema metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    arrow = pa.table({name: pa.array(values) for name, values in table.columns.items()})
    metadata = {f'unit.{k}': v for k, v in table.units.items()}
    pq.write_table(arrow.replace_schema_metadata(metadata), path)


def _write(write, table, path):
    """Write to PATH.part and rename: a failed write never leaves a file under the name."""
    part = path + '.part'
    try:
        write(table, part)
        os.replace(part, path)
    except BaseException:
        if os.path.exists(part):
            os.remove(part)
        raise


def main(args):
    """Run `drivetrain-sim export`; return the exit code."""
    if not (args.csv or args.parquet):
        raise ValueError('nothing to write: give --csv OUT.csv and/or --parquet OUT.parquet')
    _output.refuse_existing([args.csv, args.parquet], args.force)
    from ..files.chain_recording import is_described, read_chain
    from ..files.recording import read_run
    from ..files.run_table import chain_table, table
    if is_described(args.file):
        # Its joint_states are the described inertias: columns by element name.
        result = chain_table(read_chain(args.file, args.namespace))
    else:
        result = table(read_run(args.file, args.namespace))
    for path, write in ((args.csv, write_csv), (args.parquet, write_parquet)):
        if path:
            _write(write, result, path)
            print(f'wrote {path} ({len(result)} rows, {len(result.columns)} columns)')
    return 0
