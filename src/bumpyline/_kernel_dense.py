"""The compiled relaxation of a dense random monolayer: soft discs pushed apart by FIRE.

Contract: `relax(x, y, lx, ly, tol, max_iter)` moves the N points (x, y) of a periodic lx x ly
rectangle in place, in units of the disc diameter, until no two are closer than 1 - tol
(minimum image), by minimising the harmonic overlap energy

    U = sum over pairs with r_ij < 1 of (1 - r_ij)^2 / 2

with FIRE, the fast inertial relaxation engine (E. Bitzek, P. Koskinen, F. Gähler,
M. Moseler & P. Gumbsch, Phys. Rev. Lett. 97, 170201 (2006)), and returns (iterations, the
largest overlap 1 - min r_ij left).  Started from uniform random points this is the quench of
O'Hern, Silbert, Liu & Nagel (Phys. Rev. E 68, 011306 (2003)): below the jamming density the
energy falls to zero and the discs stop overlapping.  Like the other kernels it takes arrays
and scalars only and draws no random numbers (`bumpyline.plane.dense_tile` draws the start);
it imports nothing from the package.  Deterministic: the same input gives the same bytes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["relax", "FIRE_DT", "FIRE_DT_MAX"]

#: FIRE's parameters (Bitzek et al. 2006, their suggested values), in the units of the kernel:
#: diameter 1, spring constant 1, mass 1 (a contact's period is 2 pi).
FIRE_DT = 0.1
FIRE_DT_MAX = 1.0
_N_MIN = 5
_F_INC = 1.1
_F_DEC = 0.5
_ALPHA0 = 0.1
_F_ALPHA = 0.99
#: Iterations without a new smallest largest overlap before a quench (v = 0).
_PATIENCE = 50


@njit(cache=True)
def _bin(x, y, lx, ly, ncx, ncy, head, nxt):
    """Linked cell list: head[cell] is its first point, nxt[i] the next in i's cell."""
    head[:] = -1
    for i in range(x.shape[0]):
        cx = int(x[i] / lx * ncx)
        cy = int(y[i] / ly * ncy)
        if cx >= ncx:
            cx = ncx - 1
        if cy >= ncy:
            cy = ncy - 1
        c = cx * ncy + cy
        nxt[i] = head[c]
        head[c] = i


@njit(cache=True)
def _forces(x, y, lx, ly, ncx, ncy, head, nxt, fx, fy):
    """The forces -dU/dx into (fx, fy); returns (U, the largest overlap).

    Each pair is visited once: a cell's own points (i before j in its list) and four of its
    eight neighbours (the half shell), which needs ncx, ncy >= 3."""
    fx[:] = 0.0
    fy[:] = 0.0
    hx = 0.5 * lx
    hy = 0.5 * ly
    energy = 0.0
    worst = 0.0
    for cx in range(ncx):
        for cy in range(ncy):
            i = head[cx * ncy + cy]
            while i >= 0:
                for k in range(5):  # (0, 0), (1, -1), (1, 0), (1, 1), (0, 1)
                    if k == 0:
                        j = nxt[i]
                    else:
                        ox = 0 if k == 4 else 1
                        oy = k - 2 if k < 4 else 1
                        ax = cx + ox
                        if ax >= ncx:
                            ax -= ncx
                        ay = cy + oy
                        if ay < 0:
                            ay += ncy
                        elif ay >= ncy:
                            ay -= ncy
                        j = head[ax * ncy + ay]
                    while j >= 0:
                        dx = x[i] - x[j]
                        if dx > hx:
                            dx -= lx
                        elif dx < -hx:
                            dx += lx
                        dy = y[i] - y[j]
                        if dy > hy:
                            dy -= ly
                        elif dy < -hy:
                            dy += ly
                        d2 = dx * dx + dy * dy
                        if d2 < 1.0:
                            d = np.sqrt(d2)
                            ov = 1.0 - d
                            if ov > worst:
                                worst = ov
                            energy += 0.5 * ov * ov
                            if d > 0.0:
                                f = ov / d
                                fx[i] += f * dx
                                fy[i] += f * dy
                                fx[j] -= f * dx
                                fy[j] -= f * dy
                        j = nxt[j]
                i = nxt[i]
    return energy, worst


@njit(cache=True)
def relax(x, y, lx, ly, tol, max_iter, dt_max=0.5):
    """FIRE on the overlap energy until the largest overlap is at most `tol` (module
    docstring); x, y in [0, lx) x [0, ly) in diameters, moved in place and kept in the box.
    Returns (iterations, largest overlap)."""
    n = x.shape[0]
    ncx = int(lx)  # cells of side >= 1, the range of the force
    ncy = int(ly)
    head = np.empty(ncx * ncy, dtype=np.int64)
    nxt = np.empty(n, dtype=np.int64)
    vx = np.zeros(n)
    vy = np.zeros(n)
    fx = np.zeros(n)
    fy = np.zeros(n)
    dt = FIRE_DT
    alpha = _ALPHA0
    positive = 0
    _bin(x, y, lx, ly, ncx, ncy, head, nxt)
    _, worst = _forces(x, y, lx, ly, ncx, ncy, head, nxt, fx, fy)
    it = 0
    best = worst
    since = 0
    while worst > tol and it < max_iter:
        it += 1
        # a large system's global power stays positive while a few of its contacts oscillate
        # undamped: quench (as FIRE does at P <= 0) when the largest overlap has not improved
        # for _PATIENCE iterations
        since += 1
        if worst < best:
            best = worst
            since = 0
        elif since > _PATIENCE:
            since = 0
            best = worst
            positive = 0
            dt = FIRE_DT
            alpha = _ALPHA0
            vx[:] = 0.0
            vy[:] = 0.0
        # semi-implicit Euler, then FIRE's mixing of v towards F
        power = 0.0
        v2 = 0.0
        f2 = 0.0
        for i in range(n):
            vx[i] += dt * fx[i]
            vy[i] += dt * fy[i]
            power += fx[i] * vx[i] + fy[i] * vy[i]
            v2 += vx[i] * vx[i] + vy[i] * vy[i]
            f2 += fx[i] * fx[i] + fy[i] * fy[i]
        if power > 0.0:
            mix = alpha * np.sqrt(v2 / f2) if f2 > 0.0 else 0.0
            for i in range(n):
                vx[i] = (1.0 - alpha) * vx[i] + mix * fx[i]
                vy[i] = (1.0 - alpha) * vy[i] + mix * fy[i]
            positive += 1
            if positive > _N_MIN:
                dt = min(dt * _F_INC, dt_max)
                alpha *= _F_ALPHA
        else:
            positive = 0
            dt *= _F_DEC
            alpha = _ALPHA0
            vx[:] = 0.0
            vy[:] = 0.0
        for i in range(n):
            xi = x[i] + dt * vx[i]
            yi = y[i] + dt * vy[i]
            # back into [0, l): one period at most, as a step moves far less than lx
            if xi < 0.0:
                xi += lx
            elif xi >= lx:
                xi -= lx
            if yi < 0.0:
                yi += ly
            elif yi >= ly:
                yi -= ly
            if xi >= lx:  # -tiny + lx rounds to lx
                xi = 0.0
            if yi >= ly:
                yi = 0.0
            x[i] = xi
            y[i] = yi
        _bin(x, y, lx, ly, ncx, ncy, head, nxt)
        _, worst = _forces(x, y, lx, ly, ncx, ncy, head, nxt, fx, fy)
    return it, worst
