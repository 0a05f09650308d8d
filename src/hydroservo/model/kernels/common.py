"""What the paper's kernel (:mod:`hydroservo.model.kernel`) and the drive kernel
(:mod:`.drive`) share besides the compensations: the rows of their output, their run
statuses and the command table's interpolation."""

from __future__ import annotations

from numba import njit

__all__ = ["OUTPUT_NAMES", "NOUT", "STATUS", "interp"]

# Rows of a kernel's output array ``out`` (shape (len(OUTPUT_NAMES), n_max)): time (s),
# tool position, tool velocity and command (the contour's length unit), on the grid.
OUTPUT_NAMES = ("t", "x", "y", "vx", "vy", "xc", "yc")
_OUT = {name: i for i, name in enumerate(OUTPUT_NAMES)}
O_T, O_X, O_Y, O_VX, O_VY, O_XC, O_YC = (_OUT[name] for name in OUTPUT_NAMES)
NOUT = len(OUTPUT_NAMES)

STATUS = {
    0: "running",
    1: "completed",
    2: "diverged",
    3: "time limit reached",
    4: "friction events chattered (too many in one step)",
}
RUNNING, COMPLETED, DIVERGED, TIMEOUT, CHATTER = 0, 1, 2, 3, 4


@njit(cache=True, inline="always", error_model="numpy")
def interp(t, ct, cv, cur):
    """Linear interpolation of the command table at t; ``cur[0]`` caches the interval."""
    n = ct.shape[0]
    i = cur[0]
    while i < n - 2 and t >= ct[i + 1]:
        i += 1
    while i > 0 and t < ct[i]:
        i -= 1
    cur[0] = i
    if t <= ct[0]:
        return cv[0]
    if t >= ct[n - 1]:
        return cv[n - 1]
    w = (t - ct[i]) / (ct[i + 1] - ct[i])
    return cv[i] + w * (cv[i + 1] - cv[i])
