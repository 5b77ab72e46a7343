"""The whole suite: the test processes' children take Ctrl-C as a user's processes do.

And numba's thread pool is launched at its full size before any test runs: a pool
launched while a test's child set-up had NUMBA_NUM_THREADS=1 in the environment (a dask
LocalCluster's workers) would stay at one thread for the whole session, and the tests
that compare one thread with two could not ask for two.

A test run started as a background job (``./test.sh &``, or by a runner without job control)
inherits SIGINT ignored, and an ignored signal stays ignored across ``exec``: every node
process a test starts would then ignore the SIGINT that the test sends it. A handler is
reset to the default on ``exec``, so installing Python's own handler here gives each child
the default disposition, whatever the shell did.
"""

import signal

signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_configure(config) -> None:
    """Launch numba's thread pool now, at NUMBA_NUM_THREADS (if numba is installed)."""
    try:
        from numba.np.ufunc import parallel
    except ImportError:
        return
    parallel._launch_threads()
