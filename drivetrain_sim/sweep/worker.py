"""
Preload of a sweep's local Dask workers: a Ctrl-C is the client's to handle.

A Ctrl-C in a terminal reaches every process of the foreground group, the
LocalCluster's worker processes too; each would print its own traceback
while the client is already closing the cluster and saying, in one line,
what is on disk. So a local worker ignores SIGINT and is closed by the
client (or ends with it). Workers of a cluster the user started are not
touched. No ROS imports.
"""

import signal


def dask_setup(worker):
    """Dask preload hook, run in the worker process at start: ignore SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
