"""Path error e_p, nearest point and desired velocity (the paper's PEROR), compiled.

e_p is the distance from the tool to the nearest point of the commanded path (its first
segment extended backwards, its last forwards), positive when the tool lies to the left
of the path seen along the direction of travel. Where the nearest point is a corner
vertex, the distance is to the vertex and the travel direction there is perpendicular to
(tool - vertex), oriented along the motion (docs/model.md section 3).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroservo.motion.segments import GEO, LINE

__all__ = ["nearest_point", "path_errors"]

_KIND, _SX, _SY, _EX, _EY = GEO["KIND"], GEO["SX"], GEO["SY"], GEO["EX"], GEO["EY"]
_CX, _CY, _R, _ORIENT = GEO["CX"], GEO["CY"], GEO["R"], GEO["ORIENT"]
_A0, _SWEEP, _LEN, _SPEED = GEO["A0"], GEO["SWEEP"], GEO["LEN"], GEO["SPEED"]
_TSX, _TSY, _TEX, _TEY = GEO["TSX"], GEO["TSY"], GEO["TEX"], GEO["TEY"]
_RAPID, _S0 = GEO["RAPID"], GEO["S0"]

TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def _vertex(px, py, vx, vy, tix, tiy, tox, toy, dist):
    """Signed error and travel direction for a tool whose nearest point is a vertex."""
    wx, wy = px - vx, py - vy
    # Outside of the turn: the side the sum of the two left normals points away from.
    nx, ny = -tiy - toy, tix + tox
    if nx * nx + ny * ny < 1e-24:
        nx, ny = -tiy, tix
    side = wx * nx + wy * ny
    err = dist if side >= 0.0 else -dist
    mx, my = tix + tox, tiy + toy
    if dist > 1e-15:
        dx, dy = -wy / dist, wx / dist
        if dx * mx + dy * my < 0.0:
            dx, dy = -dx, -dy
    else:
        norm = math.hypot(mx, my)
        if norm > 1e-15:
            dx, dy = mx / norm, my / norm
        else:
            dx, dy = tox, toy
    return err, dx, dy


@njit(cache=True, inline="always")
def _within_sweep(rx, ry, geo, i):
    """Whether the direction (rx, ry) from arc ``i``'s centre lies within the arc's sweep."""
    o, cx, cy, sweep = geo[i, _ORIENT], geo[i, _CX], geo[i, _CY], geo[i, _SWEEP]
    after_start = o * ((geo[i, _SX] - cx) * ry - (geo[i, _SY] - cy) * rx) >= 0.0
    before_end = o * (rx * (geo[i, _EY] - cy) - ry * (geo[i, _EX] - cx)) >= 0.0
    if sweep >= TWO_PI - 1e-12:
        return True
    if sweep <= math.pi:
        return after_start and before_end
    return after_start or before_end


@njit(cache=True, inline="always")
def _turned(delta):
    """``delta % TWO_PI`` (Python's float modulo, bit for bit), without the library call
    for the angles an arc gives (within one turn either side)."""
    if 0.0 <= delta < TWO_PI:
        return delta
    if -TWO_PI <= delta < 0.0:
        return delta + TWO_PI  # what % gives here: fmod returns delta, then adds TWO_PI
    return delta % TWO_PI


# The nearest point is searched along the path within this distance of the previous one
# (plus a multiple of the current error), so a contour that comes back close to itself
# does not make the error jump to the other pass.
REACH_MIN = 0.01  # in
REACH_PER_ERROR = 10.0


@njit(cache=True)
def nearest_point(px, py, geo, hint=-1, reach=math.inf):
    """Nearest point of the path to the tool at (px, py).

    Parameters
    ----------
    px, py : float
        Tool position, in.
    geo : ndarray
        Contour geometry table (``Contour.geometry``).
    hint : int
        Segment of the previous nearest point (-1: search the whole path).
    reach : float
        Path distance (in) around the hint segment that is searched.

    Returns
    -------
    err : float
        Signed path error e_p, in (> 0: tool left of the path).
    qx, qy : float
        Nearest point (xd, yd).
    dx, dy : float
        Unit travel direction there.
    seg : int
        Index of the segment that holds the nearest point (the later one at a vertex).
    s : float
        Path position of the nearest point, in.
    """
    n = geo.shape[0]
    lo, hi = 0, n - 1
    if hint >= 0:
        s_lo = geo[hint, _S0] - reach
        s_hi = geo[hint, _S0] + geo[hint, _LEN] + reach
        lo = max(hint - 1, 0)
        while lo > 0 and geo[lo - 1, _S0] + geo[lo - 1, _LEN] >= s_lo:
            lo -= 1
        hi = min(hint + 1, n - 1)
        while hi < n - 1 and geo[hi + 1, _S0] <= s_hi:
            hi += 1
    best = math.inf
    best_seg = lo
    best_qx = best_qy = best_s = 0.0
    best_vertex = -1  # -1: interior; k: vertex at the start of segment k (k = n: end)
    best_err = best_dx = best_dy = 0.0
    # The table is read as geo[i, column], never through a row view geo[i]: each view
    # costs a reference count, which was half the time of a whole run's path error.
    for i in range(lo, hi + 1):
        if geo[i, _RAPID] != 0.0:
            continue
        sx, sy, s0 = geo[i, _SX], geo[i, _SY], geo[i, _S0]
        if geo[i, _KIND] == LINE:
            ux, uy, length = geo[i, _TSX], geo[i, _TSY], geo[i, _LEN]
            lam = (px - sx) * ux + (py - sy) * uy
            vertex = -1
            if lam < 0.0 and i > 0:
                lam, vertex = 0.0, i
            elif lam > length and i < n - 1:
                lam, vertex = length, i + 1
            qx, qy = sx + lam * ux, sy + lam * uy
            dist = math.sqrt((px - qx) ** 2 + (py - qy) ** 2)
            if dist < best:
                best, best_seg, best_qx, best_qy, best_vertex = dist, i, qx, qy, vertex
                best_err = ux * (py - qy) - uy * (px - qx)
                best_dx, best_dy = ux, uy
                best_s = s0 + lam
        else:
            cx, cy, radius, o = geo[i, _CX], geo[i, _CY], geo[i, _R], geo[i, _ORIENT]
            rx, ry = px - cx, py - cy
            r = math.sqrt(rx * rx + ry * ry)
            if r > 0.0 and _within_sweep(rx, ry, geo, i):
                qx, qy = cx + radius * rx / r, cy + radius * ry / r
                dist = abs(r - radius)
                if dist < best:
                    best, best_seg, best_qx, best_qy, best_vertex = dist, i, qx, qy, -1
                    best_err = o * (radius - r)
                    best_dx = -o * (qy - cy) / radius
                    best_dy = o * (qx - cx) / radius
                    delta = _turned((math.atan2(ry, rx) - geo[i, _A0]) * o)
                    best_s = s0 + radius * min(delta, geo[i, _SWEEP])
            else:
                ex, ey = geo[i, _EX], geo[i, _EY]
                d_start = math.sqrt((px - sx) ** 2 + (py - sy) ** 2)
                d_end = math.sqrt((px - ex) ** 2 + (py - ey) ** 2)
                if d_start <= d_end:
                    dist, qx, qy, vertex, sv = d_start, sx, sy, i, s0
                else:
                    dist, qx, qy, vertex, sv = d_end, ex, ey, i + 1, s0 + geo[i, _LEN]
                if dist < best:
                    best, best_seg, best_qx, best_qy, best_vertex = dist, i, qx, qy, vertex
                    best_s = sv
    if best_vertex >= 0:
        k = best_vertex
        # A pass's end (the path's ends, or a join with a rapid) has no corner: its own tangent.
        own_in = k == 0 or geo[k - 1, _RAPID] != 0.0
        own_out = k >= n or geo[k, _RAPID] != 0.0
        if own_in:
            tix, tiy = geo[k, _TSX], geo[k, _TSY]
        else:
            tix, tiy = geo[k - 1, _TEX], geo[k - 1, _TEY]
        if own_out:
            tox, toy = geo[k - 1, _TEX], geo[k - 1, _TEY]
        else:
            tox, toy = geo[k, _TSX], geo[k, _TSY]
        if own_in and own_out:
            tix, tiy = geo[best_seg, _TSX], geo[best_seg, _TSY]
            tox, toy = geo[best_seg, _TEX], geo[best_seg, _TEY]
        best_err, best_dx, best_dy = _vertex(px, py, best_qx, best_qy, tix, tiy, tox, toy, best)
        best_seg = min(k, n - 1) if not own_out else k - 1
    return best_err, best_qx, best_qy, best_dx, best_dy, best_seg, best_s


_NO_FLOOR = np.empty(0, dtype=np.int64)
_NO_PINS = np.empty(0, dtype=np.bool_)


def path_errors(
    x, y, geo, err, xd, yd, vxd, vyd, seg, sd, hint=0, last_error=0.0, pass_floor=None, pinned=None
):
    """Fill e_p, nearest point, desired velocity, segment and path position per sample.

    The compiled pass (:func:`path_errors_compiled`) with every argument of one type:
    ``hint`` an int64, ``last_error`` a float, no ``pass_floor`` or ``pinned`` given as
    empty arrays (numba compiles a function again for each mix of omitted arguments).
    """
    path_errors_compiled(
        x,
        y,
        geo,
        err,
        xd,
        yd,
        vxd,
        vyd,
        seg,
        sd,
        np.int64(hint),
        float(last_error),
        _NO_FLOOR if pass_floor is None else np.ascontiguousarray(pass_floor, np.int64),
        _NO_PINS if pinned is None else np.ascontiguousarray(pinned, np.bool_),
    )


@njit(cache=True)
def path_errors_compiled(
    x, y, geo, err, xd, yd, vxd, vyd, seg, sd, hint, last_error, pass_floor, pinned
):
    """Fill e_p, nearest point, desired velocity, segment and path position per sample.

    The first sample is searched near the path's start (or, for a chunk of a long run,
    near segment ``hint`` with the reach of the previous sample's error ``last_error``),
    every later one near the previous nearest point (``REACH_MIN``, ``REACH_PER_ERROR``).
    ``pass_floor`` (one segment index per sample, or empty): the first segment of the pass
    the command is on; once the command has crossed a rapid into the next pass, the search
    starts there instead of staying on the previous pass (two passes of one outline).
    ``pinned`` (one flag per sample with ``pass_floor``, or empty): the command is on a
    rapid; the search stays at the start of the pass the rapid leads into (the tool is far
    from every pass then, and a search widened by that error could settle on the end of a
    closed outline, which is where it starts).
    """
    hint = np.int64(hint)  # not the literal 0: that compiles nearest_point a second time
    reach = REACH_MIN + REACH_PER_ERROR * abs(last_error)
    for k in range(x.shape[0]):
        hold = pinned.shape[0] > 0 and pinned[k]
        if pass_floor.shape[0] > 0 and (hold or pass_floor[k] > hint):
            hint = np.int64(pass_floor[k])
            reach = REACH_MIN
        e, qx, qy, dx, dy, s, pos = nearest_point(x[k], y[k], geo, hint, reach)
        speed = geo[s, _SPEED]
        err[k] = e
        xd[k] = qx
        yd[k] = qy
        vxd[k] = speed * dx
        vyd[k] = speed * dy
        seg[k] = s
        sd[k] = pos
        if not hold:
            hint = s
            reach = REACH_MIN + REACH_PER_ERROR * abs(e)
