"""What touches the floor: the floor contacts of a state (:class:`FloorContacts`), the ground
footprints of the soles (:class:`SoleFootprints`), and the static-support flags of a kinematic
reference (:func:`static_support_frames`).
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from ergorl.sim.arena import FLOOR_GEOM
from ergorl.sim.support import DEFAULT_SUPPORT_BUFFER_M, Point, support_polygon
from ergorl.sim.tables import ROOT_BODY, SOLE_GEOMS, box_corners

# Contact classes of a (geom1, geom2) pair, looked up in a nested-list table by both geom ids.
_NOT_FLOOR, _OTHER_ON_FLOOR = -1, -2  # else: the foot index of the sole on the floor


class FloorContacts:
    """The floor contacts of one state: one Python pass over the (few) contacts, no numpy calls."""

    def __init__(self, model: mujoco.MjModel) -> None:
        floor = model.geom(FLOOR_GEOM).id
        self.n_feet = len(SOLE_GEOMS)
        table = np.full((model.ngeom, model.ngeom), _NOT_FLOOR, dtype=np.int64)
        table[floor, :] = table[:, floor] = _OTHER_ON_FLOOR
        for foot, name in enumerate(SOLE_GEOMS):
            sole = model.geom(name).id
            table[floor, sole] = table[sole, floor] = foot
        table[floor, floor] = _NOT_FLOOR
        self._table: list[list[int]] = table.tolist()
        self.non_foot = False  # a non-sole geom touches the floor
        self.feet_in_contact: tuple[bool, ...] = (False,) * self.n_feet
        self._foot_points: list[list[list[float]]] = [[] for _ in range(self.n_feet)]
        self._data: mujoco.MjData | None = None
        self._views: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # ncon -> (contact.geom, contact.pos) views

    def update(self, data: mujoco.MjData) -> None:
        """Classify this state's contacts."""
        table = self._table
        non_foot = False
        foot_points: list[list[list[float]]] = [[] for _ in range(self.n_feet)]
        ncon = data.ncon
        if ncon:
            views = self._views.get(ncon) if data is self._data else None
            if views is None:
                views = self._contact_views(data, ncon)
            geoms, positions = views
            for (g1, g2), position in zip(geoms.tolist(), positions.tolist()):
                foot = table[g1][g2]
                if foot >= 0:
                    foot_points[foot].append(position)
                elif foot == _OTHER_ON_FLOOR:
                    non_foot = True
        self.non_foot = non_foot
        self._foot_points = foot_points
        self.feet_in_contact = tuple(map(bool, foot_points))

    def _contact_views(self, data: mujoco.MjData, ncon: int) -> tuple[np.ndarray, np.ndarray]:
        """Views of the first ``ncon`` contacts' geom pairs and positions. MuJoCo keeps the
        contact array at a fixed place in ``data``'s arena, so the views of one contact count stay
        valid while ``data`` lives (``data.contact`` itself builds a wrapper on every access)."""
        if data is not self._data:
            self._data, self._views = data, {}
        contact = data.contact
        views = (contact.geom, contact.pos)
        self._views[ncon] = views
        return views

    @property
    def points(self) -> list[Point]:
        """The sole-floor contact points (x, y) of the last update, foot by foot."""
        return [(x, y) for mine in self._foot_points for x, y, _ in mine]

    def centroid(self, foot: int) -> tuple[float, float, float]:
        """Mean position of one foot's floor contact points (that foot must be in contact)."""
        mine = self._foot_points[foot]
        n = len(mine)
        xs, ys, zs = zip(*mine)
        return sum(xs) / n, sum(ys) / n, sum(zs) / n


class SoleFootprints:
    """Ground footprints of the soles in contact: the four bottom corners of each contacting sole
    box, projected on the floor. The support polygon is their convex hull (the standard
    footprint-based support area); raw contact points would shrink it to an edge whenever a
    loaded sole tilts by a fraction of a degree under PD sag, although the foot is still flat.
    A foot's corners are recomputed only when its sole moved by more than ``tolerance_m``."""

    def __init__(self, model: mujoco.MjModel, tolerance_m: float = 1e-4) -> None:
        self._ids = [model.geom(name).id for name in SOLE_GEOMS]
        self._corners = [box_corners(model.geom_size[g], bottom_only=True) for g in self._ids]
        self.geom_ids: tuple[int, ...] = tuple(self._ids)  # per foot (SOLE_GEOMS order)
        self.corners: tuple[np.ndarray, ...] = tuple(self._corners)  # (4, 3) bottom corners, sole frame
        self._tolerance = tolerance_m
        self._cache: list[tuple[tuple[float, float, float], list[Point]] | None] = [None] * len(self._ids)
        self._data: mujoco.MjData | None = None
        self._positions: list[np.ndarray] = []  # geom_xpos rows of the soles in self._data

    def clear(self) -> None:
        """Forget the cached footprints (at the start of an episode)."""
        self._cache = [None] * len(self._ids)

    def points(self, data: mujoco.MjData, feet_in_contact: tuple[bool, ...]) -> list[Point]:
        """Footprint corners (x, y) of the feet in contact, foot by foot."""
        if data is not self._data:
            self._data, self._positions = data, [data.geom_xpos[g] for g in self._ids]
        out: list[Point] = []
        for foot, touching in enumerate(feet_in_contact):
            if touching:
                out += self._foot(data, foot)
        return out

    def _foot(self, data: mujoco.MjData, foot: int) -> list[Point]:
        geom = self._ids[foot]
        x, y, z = self._positions[foot].tolist()
        cached = self._cache[foot]
        tol = self._tolerance
        if cached is not None:
            (cx, cy, cz), points = cached
            if abs(x - cx) < tol and abs(y - cy) < tol and abs(z - cz) < tol:
                return points
        world = data.geom_xpos[geom] + self._corners[foot] @ data.geom_xmat[geom].reshape(3, 3).T
        points = [(px, py) for px, py in world[:, :2].tolist()]
        self._cache[foot] = ((x, y, z), points)
        return points


FLOOR_TOLERANCE_M = 0.02  # a kinematic pose's sole counts as on the floor this close to it


def soles_on_floor(data: mujoco.MjData, footprints: SoleFootprints, floor_tolerance_m: float) -> tuple[bool, ...]:
    """Per sole (SOLE_GEOMS order): its lowest corner is within ``floor_tolerance_m`` of the floor
    (z = 0); the floor contact of a kinematic pose, which has no contacts computed."""
    feet = []
    for foot, geom in enumerate(footprints.geom_ids):
        corners_z = data.geom_xpos[geom, 2] + footprints.corners[foot] @ data.geom_xmat[geom].reshape(3, 3)[2]
        feet.append(bool(corners_z.min() < floor_tolerance_m))
    return tuple(feet)


def sole_floor_points(model: mujoco.MjModel, data: mujoco.MjData, footprints: SoleFootprints,
                      floor_tolerance_m: float) -> list[Point]:
    """Footprint corners of the soles whose lowest corner is within ``floor_tolerance_m`` of the
    floor (z = 0): the support of a kinematic pose, which has no contacts computed."""
    return footprints.points(data, soles_on_floor(data, footprints, floor_tolerance_m))


def static_support_frames(model: mujoco.MjModel, qpos: np.ndarray, floor_tolerance_m: float = FLOOR_TOLERANCE_M,
                          buffer_m: float = DEFAULT_SUPPORT_BUFFER_M) -> np.ndarray:
    """Per frame of a kinematic reference ``qpos`` (n, nq): True where its whole-body COM lies over
    the footprint of the soles on (within ``floor_tolerance_m`` of) the floor. Quiet standing,
    stoops, squats and reaches hold it; walking steps leave it (the COM travels ahead of the
    stance foot), and so do demonstrations that are unbalanced for this body."""
    data = mujoco.MjData(model)
    footprints = SoleFootprints(model)
    root = model.body(ROOT_BODY).id
    out = np.zeros(len(qpos), dtype=bool)
    for k, q in enumerate(np.asarray(qpos, dtype=float)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        polygon = support_polygon(sole_floor_points(model, data, footprints, floor_tolerance_m), buffer_m)
        com = data.subtree_com[root]
        out[k] = polygon is not None and polygon.margin(float(com[0]), float(com[1])) >= 0.0
    return out


def reference_static_support(model: mujoco.MjModel, reference: Mapping[str, np.ndarray]) -> np.ndarray:
    """The reference's per-frame ``static_support`` flags (written by retargeting), computed by
    :func:`static_support_frames` from its ``qpos`` when the reference has none."""
    static = reference.get("static_support")
    return static_support_frames(model, reference["qpos"]) if static is None else np.asarray(static, dtype=bool)
