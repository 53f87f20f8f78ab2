"""Thread counts of the numerical libraries, set deliberately for a block of code.

On a small machine shared with other work, small GEMMs can run slower on two BLAS threads
than on one, and numba's parallel loops should use the run's thread count; bit-identical
resume also needs the same thread counts.  These context managers set the counts on entry
and restore the previous ones on exit::

    from cfframe.numerics.threads import thread_limits

    with thread_limits(1):
        ...  # one BLAS thread, one numba thread
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["blas_threads", "numba_threads", "thread_limits"]


@contextlib.contextmanager
def numba_threads(n: int) -> Iterator[None]:
    """numba's parallel thread count set to ``n`` inside the block, restored after.

    ``n`` is clipped to ``[1, NUMBA_NUM_THREADS]`` (numba cannot start more threads than
    its pool holds).  Without numba installed, the block runs unchanged.
    """
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        yield
        return
    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(old)


def blas_threads(n: int | None):
    """A context manager limiting the BLAS libraries to ``n`` threads (threadpoolctl).

    It is ``threadpoolctl.threadpool_limits(limits=n, user_api="blas")`` itself: the limit
    applies when it is created and is undone on leaving the ``with`` block.  ``n = None``
    leaves the thread counts as they are.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=n, user_api="blas")


def thread_limits(n: int | None) -> contextlib.AbstractContextManager:
    """BLAS and numba both limited to ``n`` threads; ``n = None``: leave both as they are."""
    if n is None:
        return contextlib.nullcontext()
    stack = contextlib.ExitStack()
    try:
        stack.enter_context(blas_threads(n))
        stack.enter_context(numba_threads(n))
    except BaseException:
        stack.close()
        raise
    return stack
