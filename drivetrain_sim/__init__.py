"""drivetrain_sim: torsional vibrations of a car drivetrain with a tuned absorber."""


def single_threaded_blas():
    """
    Keep OpenBLAS to one thread in this process.

    The model's matrices are 10×10 at most: BLAS threads only add wake-ups
    and spinning that double the CPU a real-time loop uses (measured: 305 µs
    of wall time and 590 µs of CPU per 1-ms cycle with two threads, 207 µs
    of both with one).
    """
    # scipy ships an OpenBLAS of its own: load it first, so the limit reaches it.
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits
    threadpool_limits(limits=1, user_api='blas')


def version():
    """Return the package's installed version number, or 'unknown' outside an install."""
    from importlib.metadata import PackageNotFoundError, version as installed
    try:
        return installed('drivetrain_sim')
    except PackageNotFoundError:
        return 'unknown'
