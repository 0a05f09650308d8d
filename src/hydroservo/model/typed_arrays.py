"""Arrays as the compiled kernels take them: one memory layout and one write flag.

numba compiles a kernel once for every combination of argument types it is called with,
and an array's type includes its layout (contiguous or not) and whether it is read-only.
A frozen :class:`~hydroservo.simulation.trace.Trace` holds read-only arrays; a streamed run's
chunks are writable; a slice of a table may be strided. Passed as they come, one kernel
compiled two or three times on a cold cache (about a second each). :func:`inputs` gives
every input array one type: C-contiguous and read-only (a view; no copy unless the
array is strided or of another dtype).
"""

from __future__ import annotations

import numpy as np

__all__ = ["inputs"]


def inputs(*arrays: np.ndarray, dtype=None) -> tuple[np.ndarray, ...]:
    """Read-only, C-contiguous views of ``arrays`` (each converted to ``dtype`` if given;
    the values are never changed)."""
    views = []
    for a in arrays:
        view = np.ascontiguousarray(a, dtype=dtype).view()
        view.flags.writeable = False
        views.append(view)
    return tuple(views)
