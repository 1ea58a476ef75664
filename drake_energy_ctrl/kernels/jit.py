"""numba's ``njit`` with an on-disk cache where one can be written, in memory otherwise.

The kernels of this package are compiled on first use (a few seconds) and the
machine code is cached (``cache=True``), so later processes load it in a
fraction of a second.  numba keeps the cache in ``__pycache__`` beside the
source, or in the user's cache folder when the package folder is read-only
(an installed package), or in ``NUMBA_CACHE_DIR`` if that is set.  When none
of them is writable numba refuses ``cache=True`` when the function is
decorated; then the kernels are compiled in memory in each process, which is
slower to start but gives the same results.
"""

from __future__ import annotations

import logging

import numba

_log = logging.getLogger(__name__)
_warned = False


def njit(function):
    """``numba.njit(cache=True)(function)``, or without the cache when no cache folder is writable."""
    global _warned
    try:
        return numba.njit(cache=True)(function)
    except RuntimeError as error:  # numba: "cannot cache function ...: no locator available"
        if not _warned:
            _log.warning(
                "numba cannot write a kernel cache (%s); compiling the kernels in memory "
                "(set NUMBA_CACHE_DIR to a writable folder to keep them)",
                error,
            )
            _warned = True
        return numba.njit(cache=False)(function)
