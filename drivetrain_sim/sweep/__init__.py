"""
Design studies: many absorbers over many drives, serially or on a Dask cluster.

The spec, the runs (through ros.simulate for recorded drives), the engines
and the Parquet table. Imports core, sizing, files and ros.
"""

__all__ = [
    'engine',
    'metrics',
    'plan',
    'run',
    'spec',
    'table',
    'worker',
]
