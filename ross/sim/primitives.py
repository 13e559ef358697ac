"""Analytic scene primitives of the twin and their vectorised ray / column intersection.

Three kinds, each a struct of arrays in world coordinates (metres):

* :class:`Cylinders` — vertical cylinders (tree trunks, poles, persons' bodies, stands).
* :class:`Ellipsoids` — axis-aligned ellipsoids (canopies, bushes, rubble, heads).
* :class:`Polytopes` — convex polytopes given by up to 8 half-spaces ``n·p <= d`` (boxes for
  vehicles, buildings, barriers, logs and fence panels; octahedral radar reflectors).

Every primitive carries a RELLIS-3D ``label`` and a radar ``strength`` multiplier (per-object
variety of backscatter). Ray functions take pairs ``(origin (P, 3), direction (P, 3), index
(P,))`` — one ray against one primitive each — and return the entry distance ``t (P,)``
(``inf`` for a miss). Column functions give the vertical extent of a primitive above given
``(x, y)`` points: ``(z_bottom, z_top, inside)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

MAX_PLANES = 8


@numba.njit(cache=True, nogil=True)
def _ellipsoid_ray(o: np.ndarray, d: np.ndarray, k: np.ndarray, centre: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Entry distance of ray ``i`` into ellipsoid ``k[i]`` (inf for a miss or one behind the origin)."""
    t = np.empty(len(k))
    for i in range(len(k)):
        a = 0.0
        b = 0.0
        c = -1.0
        for j in range(3):
            inv = 1.0 / axes[k[i], j]
            oc = (o[i, j] - centre[k[i], j]) * inv
            dc = d[i, j] * inv
            a += dc * dc
            b += oc * dc
            c += oc * oc
        disc = b * b - a * c
        t[i] = np.inf
        if disc >= 0.0:
            ti = (-b - np.sqrt(disc)) / a
            if ti > 0.0:
                t[i] = ti
    return t


@dataclass
class Cylinders:
    """Vertical cylinders: centre ``xy (N, 2)``, ``z0``/``z1`` bottom/top, ``radius``."""

    xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    z0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    z1: np.ndarray = field(default_factory=lambda: np.zeros(0))
    radius: np.ndarray = field(default_factory=lambda: np.zeros(0))
    label: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    strength: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.z0)

    @property
    def bound_r(self) -> np.ndarray:
        return self.radius

    @property
    def z_range(self) -> tuple[np.ndarray, np.ndarray]:
        return self.z0, self.z1

    def ray(self, o: np.ndarray, d: np.ndarray, k: np.ndarray) -> np.ndarray:
        cx, cy, r = self.xy[k, 0], self.xy[k, 1], self.radius[k]
        z0, z1 = self.z0[k], self.z1[k]
        ox, oy = o[:, 0] - cx, o[:, 1] - cy
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = ox * d[:, 0] + oy * d[:, 1]
        c = ox**2 + oy**2 - r**2
        disc = b * b - a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            t_side = (-b - np.sqrt(disc)) / a
        z_side = o[:, 2] + t_side * d[:, 2]
        ok = (disc >= 0) & (a > 1e-12) & (t_side > 0) & (z_side >= z0) & (z_side <= z1)
        t = np.where(ok, t_side, np.inf)
        # top cap (seen from above)
        with np.errstate(invalid="ignore", divide="ignore"):
            t_cap = (z1 - o[:, 2]) / d[:, 2]
        px, py = ox + t_cap * d[:, 0], oy + t_cap * d[:, 1]
        cap = (d[:, 2] < 0) & (t_cap > 0) & (px**2 + py**2 <= r**2)
        return np.where(cap & (t_cap < t), t_cap, t)

    def normal(self, p: np.ndarray, k: np.ndarray) -> np.ndarray:
        n = np.zeros_like(p)
        n[:, 0] = p[:, 0] - self.xy[k, 0]
        n[:, 1] = p[:, 1] - self.xy[k, 1]
        top = np.abs(p[:, 2] - self.z1[k]) < 1e-3
        n[top] = (0.0, 0.0, 1.0)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

    def column(self, x: np.ndarray, y: np.ndarray, k: np.ndarray, dilate: float) -> tuple[np.ndarray, ...]:
        r = np.maximum(self.radius[k], dilate)
        inside = (x - self.xy[k, 0]) ** 2 + (y - self.xy[k, 1]) ** 2 <= r**2
        return self.z0[k], self.z1[k], inside


@dataclass
class Ellipsoids:
    """Axis-aligned ellipsoids: ``centre (N, 3)``, semi-axes ``axes (N, 3)``."""

    centre: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    axes: np.ndarray = field(default_factory=lambda: np.ones((0, 3)))
    label: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    strength: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.centre)

    @property
    def xy(self) -> np.ndarray:
        return self.centre[:, :2]

    @property
    def bound_r(self) -> np.ndarray:
        return np.max(self.axes[:, :2], axis=1)

    @property
    def z_range(self) -> tuple[np.ndarray, np.ndarray]:
        return self.centre[:, 2] - self.axes[:, 2], self.centre[:, 2] + self.axes[:, 2]

    def ray(self, o: np.ndarray, d: np.ndarray, k: np.ndarray) -> np.ndarray:
        return _ellipsoid_ray(np.ascontiguousarray(o, np.float64), np.ascontiguousarray(d, np.float64),
                              np.ascontiguousarray(k, np.int64), np.ascontiguousarray(self.centre, np.float64),
                              np.ascontiguousarray(self.axes, np.float64))

    def chord(self, o: np.ndarray, d: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Length inside ellipsoid ``k`` of the line ``o + t d`` (0 for a miss); ``d`` unit."""
        inv = 1.0 / self.axes[k]
        oc, dc = (o - self.centre[k]) * inv, d * inv
        a, b, c = (dc * dc).sum(1), (oc * dc).sum(1), (oc * oc).sum(1) - 1.0
        disc = np.clip(b * b - a * c, 0.0, None)
        return 2.0 * np.sqrt(disc) / a

    def normal(self, p: np.ndarray, k: np.ndarray) -> np.ndarray:
        n = (p - self.centre[k]) / self.axes[k] ** 2
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

    def column(self, x: np.ndarray, y: np.ndarray, k: np.ndarray, dilate: float) -> tuple[np.ndarray, ...]:
        ax = np.maximum(self.axes[k], dilate)
        q = ((x - self.centre[k, 0]) / ax[:, 0]) ** 2 + ((y - self.centre[k, 1]) / ax[:, 1]) ** 2
        half = self.axes[k, 2] * np.sqrt(np.clip(1.0 - q, 0.0, 1.0))
        return self.centre[k, 2] - half, self.centre[k, 2] + half, q <= 1.0


@dataclass
class Polytopes:
    """Convex polytopes ``{p : n_i·p <= d_i}``: ``planes (N, 8, 4)`` rows ``(nx, ny, nz, d)``.

    Unused plane slots are ``(0, 0, 0, 1)`` (always satisfied). ``xy``/``radius`` bound the
    footprint, ``zlim (N, 2)`` the height.
    """

    planes: np.ndarray = field(default_factory=lambda: np.zeros((0, MAX_PLANES, 4)))
    xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    radius: np.ndarray = field(default_factory=lambda: np.zeros(0))
    zlim: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    label: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    strength: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.planes)

    @property
    def bound_r(self) -> np.ndarray:
        return self.radius

    @property
    def z_range(self) -> tuple[np.ndarray, np.ndarray]:
        return self.zlim[:, 0], self.zlim[:, 1]

    def ray(self, o: np.ndarray, d: np.ndarray, k: np.ndarray) -> np.ndarray:
        pl = self.planes[k]  # (P, 8, 4)
        n, dd = pl[..., :3], pl[..., 3]
        num = dd - np.einsum("pij,pj->pi", n, o)
        den = np.einsum("pij,pj->pi", n, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = num / den
        enter = np.where(den < -1e-12, tt, -np.inf).max(axis=1)
        exit_ = np.where(den > 1e-12, tt, np.inf).min(axis=1)
        parallel_out = np.any((np.abs(den) <= 1e-12) & (num < 0), axis=1)
        hit = (enter <= exit_) & (enter > 0) & ~parallel_out
        return np.where(hit, enter, np.inf)

    def normal(self, p: np.ndarray, k: np.ndarray) -> np.ndarray:
        pl = self.planes[k]
        slack = np.einsum("pij,pj->pi", pl[..., :3], p) - pl[..., 3]
        slack = np.where(np.linalg.norm(pl[..., :3], axis=2) > 0, slack, -np.inf)
        best = np.argmax(slack, axis=1)
        return pl[np.arange(len(k)), best, :3]

    def column(self, x: np.ndarray, y: np.ndarray, k: np.ndarray, dilate: float) -> tuple[np.ndarray, ...]:
        pl = self.planes[k]
        nx, ny, nz, dd = pl[..., 0], pl[..., 1], pl[..., 2], pl[..., 3]
        rest = dd - nx * x[:, None] - ny * y[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = rest / nz
        upper = np.where(nz > 1e-9, bound, np.inf).min(axis=1)
        lower = np.where(nz < -1e-9, bound, -np.inf).max(axis=1)
        flat = np.abs(nz) <= 1e-9
        side_ok = np.all(~flat | (rest >= -dilate * np.hypot(nx, ny)), axis=1)
        upper = np.minimum(upper, self.zlim[k, 1])
        lower = np.maximum(lower, self.zlim[k, 0])
        return lower, upper, side_ok & (upper > lower)


def box_planes(cx: float, cy: float, z0: float, z1: float, length: float, width: float, yaw: float) -> np.ndarray:
    """The 8 plane rows of a yawed box (6 faces + 2 unused slots)."""
    c, s = np.cos(yaw), np.sin(yaw)
    ex, ey = np.array([c, s]), np.array([-s, c])
    centre = np.array([cx, cy])
    rows = []
    for e, h in ((ex, length / 2), (ey, width / 2)):
        for sign in (1.0, -1.0):
            n = sign * e
            rows.append([n[0], n[1], 0.0, float(n @ centre + h)])
    rows.append([0.0, 0.0, 1.0, z1])
    rows.append([0.0, 0.0, -1.0, -z0])
    rows += [[0.0, 0.0, 0.0, 1.0]] * (MAX_PLANES - len(rows))
    return np.array(rows)


def octahedron_planes(cx: float, cy: float, cz: float, a: float, yaw: float = 0.0) -> np.ndarray:
    """The 8 plane rows of a regular octahedron ``|x'|+|y'|+|z'| <= a`` (vertex up), yawed."""
    c, s = np.cos(yaw), np.sin(yaw)
    rows = []
    for sx in (1, -1):
        for sy in (1, -1):
            for sz in (1, -1):
                lx, ly = sx / np.sqrt(3), sy / np.sqrt(3)
                n = np.array([c * lx - s * ly, s * lx + c * ly, sz / np.sqrt(3)])
                rows.append([n[0], n[1], n[2], float(n @ [cx, cy, cz] + a / np.sqrt(3))])
    return np.array(rows)


@dataclass
class Scene:
    """All primitives of a world, grouped by kind."""

    cylinders: Cylinders = field(default_factory=Cylinders)
    ellipsoids: Ellipsoids = field(default_factory=Ellipsoids)
    polytopes: Polytopes = field(default_factory=Polytopes)

    def kinds(self) -> list[Cylinders | Ellipsoids | Polytopes]:
        return [self.cylinders, self.ellipsoids, self.polytopes]

    def __len__(self) -> int:
        return sum(len(k) for k in self.kinds())
