"""Waterline: closed cutter-location loops at a fixed tip height.

At height ``z`` the cutter's tip may go wherever the drop-cutter height is below ``z``; the
waterline is the boundary of the region where it is not, i.e. where the cutter with its
tip at ``z`` touches or cuts the mesh. We look at that region along X and Y fibres ``sampling``
mm apart (the grid lines), with an exact contact test per fibre node (the drop-cutter kernel
with highest-first early exit: ``drop >= z``), find each change along a fibre to 1e-10 mm
(regula falsi on the drop height, bisection across a silhouette), and join the crossings
cell by cell (marching squares; a saddle cell is decided by its centre). The fibre crossings are exact CL points on the
waterline; between them the loop is straight.

Degenerate heights are not special: the contact test treats ``drop >= z - POINT`` as
contact, so a slice through a ring of vertices or exactly at a horizontal facet sees one
clean region, and the grid reaches a cell beyond the mesh on every side so every loop is
closed. Features narrower than ``sampling`` between two nodes of a fibre can be missed.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from cam import tolerances
from cam.cutters import Cutter
from cam.dropcutter import (_XMAX, _XMIN, _YMAX, _YMIN, _ZMAX, PARALLEL_MIN, MeshIndex, _drop_one,
                            _touches)
from cam.errors import InvalidInput

__all__ = ["waterline"]


def _nodes(*args):
    """Contact test at every grid node: (mx, my) bool."""
    mx, my = args[-3], args[-2]
    # waking the worker threads costs more than a small grid (~10 ms on a loaded machine)
    return (_nodes_par if mx * my >= 50 * PARALLEL_MIN else _nodes_ser)(*args)


def _nodes_kernel(args_T, code, R, rc, a, cot, H, start, items, box, ox, oy, cs, nx, ny,
           gx0, gy0, step, mx, my, z):
    B = np.zeros((mx, my), dtype=np.bool_)
    for i in prange(mx):
        for j in range(my):
            B[i, j] = _touches(code, R, rc, a, cot, H, args_T, start, items, box, ox, oy, cs, nx, ny,
                               gx0 + i * step, gy0 + j * step, z)
    return B


def _crossings(T, *args):
    """Exact crossing point along each grid edge whose two nodes disagree."""
    n = args[-5].shape[0]  # ei
    kernel = _crossings_par if n >= 2 * PARALLEL_MIN else _crossings_ser
    return kernel(T, *args)


def _crossings_kernel(T, code, R, rc, a, cot, H, start, items, box, ox, oy, cs, nx, ny,
               gx0, gy0, step, B, ei, ej, edir, z, iters):
    """Exact crossing point along each grid edge whose two nodes disagree."""
    n = ei.shape[0]
    P = np.empty((n, 2))
    for k in prange(n):
        i = ei[k]
        j = ej[k]
        x0 = gx0 + i * step
        y0 = gy0 + j * step
        dx = step if edir[k] == 0 else 0.0
        dy = 0.0 if edir[k] == 0 else step
        in0 = B[i, j]
        # f(s) = drop - z along the edge; the region is f >= 0. Where f is smooth the
        # Illinois variant of regula falsi on the drop height converges in a few probes;
        # where it jumps (a rim passing over a wall's top edge, a silhouette with drop =
        # -inf) it is left to bisection of the cheaper contact test.
        if in0:
            st, sf = 0.0, 1.0
        else:
            st, sf = 1.0, 0.0
        ft = _drop_one(code, R, rc, a, cot, H, T, start, items, box, ox, oy, cs, nx, ny,
                       x0 + st * dx, y0 + st * dy, -np.inf) - z
        ff = _drop_one(code, R, rc, a, cot, H, T, start, items, box, ox, oy, cs, nx, ny,
                       x0 + sf * dx, y0 + sf * dy, -np.inf) - z
        done = False
        if math.isfinite(ft) and math.isfinite(ff):
            side = 0
            width = abs(st - sf)
            slow = 0
            for _ in range(8):
                sn = sf - ff * (st - sf) / (ft - ff)
                if not (min(sf, st) < sn < max(sf, st)):
                    sn = 0.5 * (sf + st)
                fn = _drop_one(code, R, rc, a, cot, H, T, start, items, box, ox, oy, cs, nx, ny,
                               x0 + sn * dx, y0 + sn * dy, -np.inf) - z
                if fn >= 0.0:
                    st, ft = sn, fn
                    if side == 1:
                        ff *= 0.5
                    side = 1
                else:
                    sf, ff = sn, fn
                    if side == -1:
                        ft *= 0.5
                    side = -1
                w = abs(st - sf)
                if w * step < 1e-10 or -ff < 1e-12:
                    done = True
                    break
                # a jump makes the secant crawl: hand over to bisection early
                if w > 0.5 * width:
                    slow += 1
                    if slow == 2:
                        break
                width = w
        if not done:
            for _ in range(iters):
                if abs(st - sf) * step < 1e-10:
                    break
                mid = 0.5 * (sf + st)
                if _touches(code, R, rc, a, cot, H, T, start, items, box, ox, oy, cs, nx, ny,
                            x0 + mid * dx, y0 + mid * dy, z):
                    st = mid
                else:
                    sf = mid
        # the free end of the bracket: a tip position that does not cut
        f = sf
        P[k, 0] = x0 + f * dx
        P[k, 1] = y0 + f * dy
    return P


_nodes_par = njit(cache=True, parallel=True)(_nodes_kernel)
_nodes_ser = njit(cache=True)(_nodes_kernel)
_crossings_par = njit(cache=True, parallel=True)(_crossings_kernel)
_crossings_ser = njit(cache=True)(_crossings_kernel)


@njit(cache=True)
def _link(B, C, hid, vid, ncross):
    """Two neighbours for every crossing, from the marching-squares segments of each cell."""
    mx, my = B.shape
    nb = np.full((ncross, 2), -1, dtype=np.int64)
    for i in range(mx - 1):
        for j in range(my - 1):
            b0 = B[i, j]
            b1 = B[i + 1, j]
            b2 = B[i + 1, j + 1]
            b3 = B[i, j + 1]
            case = int(b0) | (int(b1) << 1) | (int(b2) << 2) | (int(b3) << 3)
            if case == 0 or case == 15:
                continue
            eb = hid[i, j]
            et = hid[i, j + 1]
            el = vid[i, j]
            er = vid[i + 1, j]
            if case == 5 or case == 10:
                centre = C[i, j]
                if (case == 5) == centre:
                    # cut off corners b1 (bottom/right) and b3 (top/left)
                    _pair(nb, eb, er)
                    _pair(nb, et, el)
                else:
                    # cut off corners b0 (bottom/left) and b2 (right/top)
                    _pair(nb, eb, el)
                    _pair(nb, er, et)
                continue
            ids = np.empty(2, dtype=np.int64)
            m = 0
            for e in (eb, er, et, el):
                if e >= 0:
                    ids[m] = e
                    m += 1
            _pair(nb, ids[0], ids[1])
    return nb


@njit(cache=True, inline="always")
def _pair(nb, p, q):
    if nb[p, 0] < 0:
        nb[p, 0] = q
    else:
        nb[p, 1] = q
    if nb[q, 0] < 0:
        nb[q, 0] = p
    else:
        nb[q, 1] = p


@njit(cache=True)
def _chain(nb):
    """Walk the neighbour graph into loops: (order, loop_start offsets)."""
    n = nb.shape[0]
    seen = np.zeros(n, dtype=np.bool_)
    order = np.empty(n, dtype=np.int64)
    starts = np.empty(n + 1, dtype=np.int64)
    k = 0
    nl = 0
    for s in range(n):
        if seen[s]:
            continue
        starts[nl] = k
        nl += 1
        prev = -1
        cur = s
        while True:
            seen[cur] = True
            order[k] = cur
            k += 1
            nxt = nb[cur, 0] if nb[cur, 0] != prev else nb[cur, 1]
            if nb[cur, 0] == nb[cur, 1]:
                nxt = nb[cur, 0]
            if nxt < 0 or seen[nxt]:
                break
            prev = cur
            cur = nxt
    starts[nl] = k
    return order, starts[: nl + 1]


def waterline(triangles, cutter: Cutter, z: float, *, sampling: float = 0.5) -> list[np.ndarray]:
    """Closed CL loops of ``cutter`` with its tip at height ``z`` around a triangle mesh.

    Parameters
    ----------
    triangles : (M, 3, 3) float64 or MeshIndex
        The mesh (mm), or an index already built for ``cutter``.
    cutter : Cutter
    z : float
        Tip height (mm).
    sampling : float, keyword-only
        Fibre spacing (mm): the loops are exact where they cross a fibre and straight between.

    Returns
    -------
    list of (K, 3) float64
        One array per closed loop, first point repeated at the end, all at height ``z``;
        oriented so that the material is on the right (climb milling with M3). Empty when
        the plane misses the mesh.

    Raises
    ------
    InvalidInput
        Non-positive ``sampling``, non-finite ``z``, a bad mesh or cutter.
    """
    if not (isinstance(sampling, (int, float)) and math.isfinite(sampling) and sampling > 0):
        raise InvalidInput(f"waterline sampling must be a positive number of mm, got {sampling!r}")
    z = float(z)
    if not math.isfinite(z):
        raise InvalidInput("waterline height must be finite")
    idx = triangles if isinstance(triangles, MeshIndex) else MeshIndex(triangles, cutter)
    if idx.cutter != cutter:
        raise InvalidInput("the MeshIndex was built for a different cutter")
    if idx.n_triangles == 0 or z > idx.zmax + tolerances.POINT:
        return []
    step = float(sampling)
    R = idx.R
    zq = z - tolerances.POINT
    # only triangles reaching up to z can touch (a drop never exceeds a triangle's top);
    # they are a prefix of the table, which is sorted highest first
    k = int(np.searchsorted(-idx.T[:, _ZMAX], -zq, side="right"))
    if k == 0:
        return []
    x0, x1 = idx.T[:k, _XMIN].min(), idx.T[:k, _XMAX].max()
    y0, y1 = idx.T[:k, _YMIN].min(), idx.T[:k, _YMAX].max()
    # one free node beyond the cutter's reach on every side closes every loop; the nodes
    # stay on one lattice for all heights so the fibres of successive levels line up
    ax, ay = idx.bbox[0] - R - 1.5 * step, idx.bbox[1] - R - 1.5 * step
    gx0 = ax + math.floor((x0 - R - 1.5 * step - ax) / step) * step
    gy0 = ay + math.floor((y0 - R - 1.5 * step - ay) / step) * step
    mx = int(math.ceil((x1 + R + 1.5 * step - gx0) / step)) + 1
    my = int(math.ceil((y1 + R + 1.5 * step - gy0) / step)) + 1
    if mx * my > 50_000_000:
        raise InvalidInput(f"waterline sampling {step:g} mm gives a {mx}x{my} grid; use a coarser one")
    base = (idx.code, idx.R, idx.rc, idx.a, idx.cot, idx.H, idx.start, idx.items, idx.box,
            idx.ox, idx.oy, idx.cell, idx.nx, idx.ny)
    B = _nodes(idx.T, *base, gx0, gy0, step, mx, my, zq)
    if not B.any():
        return []
    # saddle cells are decided by their centre
    C = np.zeros((mx - 1, my - 1), dtype=bool)
    sad = (B[:-1, :-1] == B[1:, 1:]) & (B[1:, :-1] == B[:-1, 1:]) & (B[:-1, :-1] != B[1:, :-1])
    si, sj = np.nonzero(sad)
    if len(si):
        Cs = _nodes(idx.T, *base, gx0 + 0.5 * step, gy0 + 0.5 * step, step, mx - 1, my - 1, zq)
        C[si, sj] = Cs[si, sj]
    hmask = B[:-1, :] != B[1:, :]
    vmask = B[:, :-1] != B[:, 1:]
    hi_, hj = np.nonzero(hmask)
    vi, vj = np.nonzero(vmask)
    nh, nv = len(hi_), len(vi)
    hid = np.full((mx - 1, my), -1, dtype=np.int64)
    vid = np.full((mx, my - 1), -1, dtype=np.int64)
    hid[hi_, hj] = np.arange(nh)
    vid[vi, vj] = nh + np.arange(nv)
    ei = np.concatenate([hi_, vi]).astype(np.int64)
    ej = np.concatenate([hj, vj]).astype(np.int64)
    edir = np.concatenate([np.zeros(nh, np.int64), np.ones(nv, np.int64)])
    iters = int(math.ceil(math.log2(step / 1e-10)))
    P = _crossings(idx.T, *base, gx0, gy0, step, B, ei, ej, edir, zq, iters)
    nb = _link(B, C, hid, vid, nh + nv)
    if np.any(nb < 0):  # cannot happen with a free border; a broken invariant, not bad input
        raise RuntimeError("waterline: open chain in the marching-squares graph")
    order, starts = _chain(nb)
    loops = []
    for a, b in zip(starts[:-1], starts[1:]):
        ids = order[a:b]
        pts = P[ids]
        if len(pts) < 3:
            continue
        # orientation from the node data: the inside node of the first crossing's edge
        k0, k1 = ids[0], ids[1]
        i, j = ei[k0], ej[k0]
        n0 = np.array([gx0 + i * step, gy0 + j * step])
        n1 = n0 + (np.array([step, 0.0]) if edir[k0] == 0 else np.array([0.0, step]))
        inside = n0 if B[i, j] else n1
        d = P[k1] - P[k0]
        w = inside - P[k0]
        if d[0] * w[1] - d[1] * w[0] > 0:  # material on the left: reverse
            pts = pts[::-1]
        loop = np.empty((len(pts) + 1, 3))
        loop[:-1, :2] = pts
        loop[-1, :2] = pts[0]
        loop[:, 2] = z
        loops.append(loop)
    return loops
