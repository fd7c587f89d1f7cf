"""Walking paths on the room floor: :class:`PathPlanner` (grid shortest paths around the
furniture, metres) and Chaikin corner cutting of its waypoints.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from reach.synth.rooms import Room


class PathPlanner:
    """Grid shortest paths on the room floor avoiding furniture footprints grown by
    ``clearance`` (m) and the walls; 8-connected grid of ``res`` m cells."""

    def __init__(self, room: Room, clearance: float = 0.32, res: float = 0.1):
        self.room, self.res, self.clearance = room, float(res), float(clearance)
        sx, sy = float(room.size[0]), float(room.size[1])
        self.nx, self.ny = int(np.ceil(sx / res)), int(np.ceil(sy / res))
        xs = (np.arange(self.nx) + 0.5) * res
        ys = (np.arange(self.ny) + 0.5) * res
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        self.centres = np.stack([X, Y], -1)
        free = (clearance < X) & (sx - clearance > X) & (clearance < Y) & (sy - clearance > Y)
        self.boxes = [b for b in room.boxes if b.centre[2] - b.size[2] / 2 < 1.2]
        pts = np.concatenate([self.centres, np.full(X.shape + (1,), 0.5)], -1)
        for b in self.boxes:
            loc = (pts - b.centre) @ b.R
            inside = np.all(np.abs(loc[..., :2]) <= b.size[:2] / 2 + clearance, axis=-1)
            free &= ~inside
        self.free = free
        idx = np.arange(self.nx * self.ny).reshape(self.nx, self.ny)
        rows, cols, w = [], [], []
        for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
            a = idx[max(0, -dx) : self.nx - max(0, dx), max(0, -dy) : self.ny - max(0, dy)]
            b = idx[max(0, dx) : self.nx - max(0, -dx) or None, max(0, dy) : self.ny - max(0, -dy) or None]
            fa = free.reshape(-1)[a.reshape(-1)]
            fb = free.reshape(-1)[b.reshape(-1)]
            ok = fa & fb
            rows.append(a.reshape(-1)[ok])
            cols.append(b.reshape(-1)[ok])
            w.append(np.full(ok.sum(), np.hypot(dx, dy) * res))
        r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
        n = self.nx * self.ny
        self.graph = coo_matrix((np.r_[ww, ww], (np.r_[r, c], np.r_[c, r])), shape=(n, n)).tocsr()

    def _cell(self, xy):
        i = int(np.clip(xy[0] / self.res, 0, self.nx - 1))
        j = int(np.clip(xy[1] / self.res, 0, self.ny - 1))
        return i, j

    def nearest_free(self, xy) -> np.ndarray:
        d = np.linalg.norm(self.centres - np.asarray(xy)[:2], axis=-1)
        d[~self.free] = np.inf
        k = np.unravel_index(np.argmin(d), d.shape)
        return self.centres[k]

    def is_free(self, xy) -> bool:
        return bool(self.free[self._cell(xy)])

    def _visible(self, a, b) -> bool:
        n = int(np.ceil(np.linalg.norm(b - a) / (self.res * 0.5))) + 1
        return all(self.free[self._cell(a + s * (b - a))] for s in np.linspace(0, 1, n))

    def path(self, start, goal) -> np.ndarray:
        """Waypoints ``(N, 2)`` from ``start (2,)`` to ``goal (2,)`` (m)."""
        start, goal = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
        s0 = start if self.is_free(start) else self.nearest_free(start)
        g0 = goal if self.is_free(goal) else self.nearest_free(goal)
        si, gi = self._cell(s0), self._cell(g0)
        a = si[0] * self.ny + si[1]
        b = gi[0] * self.ny + gi[1]
        _, pred = dijkstra(self.graph, indices=a, return_predecessors=True)
        cells = [b]
        while cells[-1] != a and pred[cells[-1]] >= 0:
            cells.append(pred[cells[-1]])
        if cells[-1] != a:  # unreachable: go straight
            pts = [start, goal]
        else:
            cells = cells[::-1]
            cpts = [self.centres[c // self.ny, c % self.ny] for c in cells]
            cpts[0], cpts[-1] = s0, g0
            # string pulling
            out = [cpts[0]]
            i = 0
            while i < len(cpts) - 1:
                j = len(cpts) - 1
                while j > i + 1 and not self._visible(cpts[i], cpts[j]):
                    j -= 1
                out.append(cpts[j])
                i = j
            pts = [start] + out[1:-1] + [goal] if len(out) > 2 else [start, goal]
            if not np.allclose(s0, start):
                pts.insert(1, s0)
            if not np.allclose(g0, goal):
                pts.insert(len(pts) - 1, g0)
        P = np.array(pts)
        keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-6]
        return P[keep]


def _chaikin(P: np.ndarray, iters: int = 2) -> np.ndarray:
    for _ in range(iters):
        if len(P) < 3:
            return P
        Q = [P[0]]
        for a, b in zip(P[:-1], P[1:]):
            Q += [0.75 * a + 0.25 * b, 0.25 * a + 0.75 * b]
        Q.append(P[-1])
        P = np.array(Q)
        P = np.delete(P, [1, len(P) - 2], axis=0)
    return P
