"""Arch analysis of a blocked orifice (plain numpy on a snapshot; runs only at
clogs, not in the step loop).

The arch is the shortest chain of grains in mutual contact that spans the
orifice from a grain resting on the bottom left of the slit to one resting on
the bottom right (a grain wider than the slit touching both edges is a chain of
one). Sites run from the left edge to the right; the first and last are
lateral, the others central. The next shell is every grain touching an arch
grain that is not in the arch and whose centre is above the bottom plate
(y > 0). SI units: positions [m].
"""
from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["ArchInfo", "find_arch", "hard_near"]

MAX_SITES = 6


class ArchInfo:
    """An arch: ``sites`` (grain ids, left edge to right edge), ``codes`` (their
    species codes), ``shell`` (grain ids of the next shell), ``completing`` (id of
    the arch grain that moved last, -1 if none). Empty ``sites``: no spanning
    chain was found (e.g. the outlet is blocked by something else)."""

    def __init__(self, sites, codes, shell, shell_codes, completing, hard_code=1):
        self.sites = list(sites)
        self.codes = list(codes)
        self.shell = list(shell)
        self.shell_codes = list(shell_codes)
        self.completing = completing
        self.hard_code = hard_code

    @property
    def size(self) -> int:
        return len(self.sites)

    @property
    def hard(self) -> int:
        return sum(c == self.hard_code for c in self.codes)

    @property
    def hard_lateral(self) -> int:
        if not self.codes:
            return 0
        ends = {0, len(self.codes) - 1}
        return sum(self.codes[k] == self.hard_code for k in ends)

    @property
    def shell_hard(self) -> int:
        return sum(c == self.hard_code for c in self.shell_codes)

    def site_codes(self) -> np.ndarray:
        """int8[6] species code by site (-1 empty); arches longer than 6 keep their
        first 5 sites and the last (lateral) one."""
        out = np.full(MAX_SITES, -1, np.int8)
        c = list(self.codes)
        if len(c) > MAX_SITES:
            c = c[:MAX_SITES - 1] + c[-1:]
        out[:len(c)] = c
        return out


def find_arch(system, search_radius: float | None = None) -> ArchInfo:
    """The arch over the orifice of a :class:`~dem_reference.system.System` now.

    search_radius: only grains whose centre is within this distance [m] of the
    orifice centre (x_c, 0) are considered (default: orifice width + 3 d)."""
    P, C = system.P, system.config
    d = system.d
    xc = 0.5 * (C.xl + C.xr)
    if search_radius is None:
        search_radius = (C.xr - C.xl) + 3.0 * d
    alive = P.alive == 1
    x, y = P.pos[:, 0], P.pos[:, 1]
    near = alive & ((x - xc) ** 2 + y ** 2 < search_radius ** 2) & (y > -P.rad)
    ov = system.wall_overlaps()
    left = near & (ov[:, 4] > 0) & (x > C.xl - d)
    right = near & (ov[:, 5] > 0) & (x < C.xr + d)
    pairs = system.contacts()
    adj: dict[int, list[int]] = {}
    for i, j in pairs:
        adj.setdefault(int(i), []).append(int(j))
        adj.setdefault(int(j), []).append(int(i))
    # BFS from every left grain, shortest chain to a right grain
    prev = {}
    q = deque()
    for i in np.flatnonzero(left):
        prev[int(i)] = -1
        q.append(int(i))
    end = -1
    while q:
        i = q.popleft()
        if right[i]:
            end = i
            break
        for j in adj.get(i, ()):
            if j not in prev and near[j]:
                prev[j] = i
                q.append(j)
    if end < 0:
        return ArchInfo([], [], [], [], -1)
    sites = []
    k = end
    while k >= 0:
        sites.append(k)
        k = prev[k]
    sites.reverse()
    in_arch = set(sites)
    shell = sorted({j for i in sites for j in adj.get(i, ()) if j not in in_arch and y[j] > 0})
    completing = max(sites, key=lambda i: (P.moved[i], i))
    return ArchInfo(sites, [int(P.spc[i]) for i in sites], shell, [int(P.spc[j]) for j in shell],
                    completing, hard_code=C.hard_code)


def hard_near(system) -> int:
    """Hard grains whose centre lies in the half circle of radius 5 d above the
    orifice centre (the same count the kernel records at each exit)."""
    P, C = system.P, system.config
    xc = 0.5 * (C.xl + C.xr)
    x, y = P.pos[:, 0], P.pos[:, 1]
    m = ((P.alive == 1) & (P.spc == C.hard_code) & (y > 0)
         & ((x - xc) ** 2 + y ** 2 < C.near_radius ** 2))
    return int(m.sum())
