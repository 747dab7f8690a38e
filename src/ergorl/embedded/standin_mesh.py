"""The stand-in's mesh layout: vertices, faces, skinning weights and joint regressor from the chains.

:class:`MeshLayout` is the shape-independent structure of the mesh: every vertex is a linear
map of :class:`~.standin_skeleton.BodyParams`. Rings of vertices interpolate between the keys
of each chain; the regressor of each joint is the uniform mean of a full ring centred on it,
and the vertices smplx reads as landmarks (nose, eyes, toes, fingertips, ...) are renumbered
to their SMPL ids.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ergorl.embedded.standin_skeleton import (
    GIRTH_GROUPS, NUM_JOINTS, PELVIS_POSITION, POINT_INDEX, BodyParams, Vec3, neutral_params,
)
from ergorl.embedded.standin_surface import SectionKey, SurfaceChain, surface_chains
from ergorl.smpl.skeleton import JOINT_INDEX, SMPL_JOINT_NAMES

NUM_VERTICES = 6890


@dataclass(frozen=True)
class MeshLayout:
    """Shape-independent structure of the mesh: vertices = linear map of ``BodyParams``."""

    key_points: np.ndarray  # (K, P) key centres as combinations of skeleton points
    key_radii: np.ndarray  # (K, 2) template semi-axes
    key_girth: np.ndarray  # (K,) girth-group index
    centre: np.ndarray  # (V, K) vertex ring centre as a combination of key centres
    radius: np.ndarray  # (V, K) vertex semi-axes as a combination of key semi-axes
    dir_u: np.ndarray  # (V, 3) cos(angle) * u of the vertex's chain
    dir_w: np.ndarray  # (V, 3) sin(angle) * w of the vertex's chain
    weights: np.ndarray  # (V, 24) skinning weights
    regressor: np.ndarray  # (24, V) joint regressor
    faces: np.ndarray  # (F, 3)
    chain: np.ndarray  # (V,) index into chain_names
    chain_names: tuple[str, ...]

    def vertices(self, params: BodyParams) -> np.ndarray:
        """(V, 3) vertex positions of the body described by ``params``."""
        centres = self.key_points @ params.points()
        semi_axes = self.key_radii * params.girth[self.key_girth]
        r = self.radius @ semi_axes
        return self.centre @ centres + r[:, :1] * self.dir_u + r[:, 1:] * self.dir_w

    def permuted(self, order: np.ndarray) -> MeshLayout:
        """The same mesh with vertex ``order[i]`` renumbered as ``i``."""
        inverse = np.argsort(order)
        return replace(
            self, centre=self.centre[order], radius=self.radius[order], dir_u=self.dir_u[order],
            dir_w=self.dir_w[order], weights=self.weights[order], regressor=self.regressor[:, order],
            faces=inverse[self.faces], chain=self.chain[order],
        )


def _ring_samples(keys: Sequence[SectionKey]) -> list[tuple[int, int, float]]:
    """(key a, key b, t) of every ring of a chain, t in [0, 1) from a to b; the last key closes it."""
    samples = [(i, i + 1, step / key.rings) for i, key in enumerate(keys[:-1]) for step in range(key.rings)]
    return samples + [(len(keys) - 1, len(keys) - 1, 0.0)]


def _radius_coefficients(a: SectionKey, b: SectionKey, t: float) -> tuple[float, float]:
    """Weights of the semi-axes of keys a and b at t: linear, or an elliptical cap at an apex."""
    if b.is_apex:
        return np.sqrt(1.0 - t * t), 0.0
    if a.is_apex:
        return 0.0, np.sqrt(t * (2.0 - t))
    return 1.0 - t, t


def _connect(ring_a: np.ndarray, ring_b: np.ndarray) -> np.ndarray:
    """Outward-facing triangles joining two consecutive rings (either may be a single apex)."""
    if ring_a.size == 1:  # start cap
        return np.stack([ring_b, np.full_like(ring_b, ring_a[0]), np.roll(ring_b, -1)], axis=1)
    if ring_b.size == 1:  # end cap
        return np.stack([ring_a, np.roll(ring_a, -1), np.full_like(ring_a, ring_b[0])], axis=1)
    a0, a1, b0, b1 = ring_a, np.roll(ring_a, -1), ring_b, np.roll(ring_b, -1)
    return np.concatenate([np.stack([a0, a1, b1], axis=1), np.stack([a0, b1, b0], axis=1)])


class _LayoutBuilder:
    """Accumulates the rows of a :class:`MeshLayout`, chain by chain."""

    def __init__(self, n_keys: int) -> None:
        self.n_keys = n_keys
        self.centre: list[np.ndarray] = []
        self.radius: list[np.ndarray] = []
        self.dir_u: list[np.ndarray] = []
        self.dir_w: list[np.ndarray] = []
        self.weights: list[np.ndarray] = []
        self.chain: list[int] = []
        self.faces: list[np.ndarray] = []
        self.joint_rings: dict[int, np.ndarray] = {}

    @property
    def n_vertices(self) -> int:
        return len(self.chain)

    def _add_ring(self, chain_index: int, chain: SurfaceChain, first_key: int,
                  a: int, b: int, t: float) -> np.ndarray:
        ka, kb = chain.keys[a], chain.keys[b]
        n = 1 if (t == 0.0 and ka.is_apex) else chain.n_around
        centre = np.zeros(self.n_keys)
        centre[first_key + a] += 1.0 - t
        centre[first_key + b] += t
        radius = np.zeros(self.n_keys)
        if n > 1:
            ra, rb = _radius_coefficients(ka, kb, t)
            radius[first_key + a] += ra
            radius[first_key + b] += rb
        axis, u = np.asarray(chain.axis), np.asarray(chain.u)
        w = np.cross(axis, u)
        angles = 2.0 * np.pi * np.arange(n) / n
        bind = np.zeros(NUM_JOINTS)
        for key, share in ((ka, 1.0 - t), (kb, t)):
            for joint, weight in key.bind.items():
                bind[JOINT_INDEX[joint]] += share * weight
        ids = np.arange(self.n_vertices, self.n_vertices + n)
        self.centre.extend([centre] * n)
        self.radius.extend([radius] * n)
        self.dir_u.extend(np.cos(angles)[:, None] * u * (n > 1))
        self.dir_w.extend(np.sin(angles)[:, None] * w * (n > 1))
        self.weights.extend([bind] * n)
        self.chain.extend([chain_index] * n)
        return ids

    def add_chain(self, chain_index: int, chain: SurfaceChain, first_key: int) -> None:
        rings = []
        for a, b, t in _ring_samples(chain.keys):
            ids = self._add_ring(chain_index, chain, first_key, a, b, t)
            start, end, _ = chain.keys[a].point
            if t == 0.0 and start == end and start in JOINT_INDEX and ids.size > 1:
                self.joint_rings.setdefault(JOINT_INDEX[start], ids)
            rings.append(ids)
        self.faces.extend(_connect(r0, r1) for r0, r1 in zip(rings[:-1], rings[1:]))

    def regressor(self) -> np.ndarray:
        missing = [SMPL_JOINT_NAMES[j] for j in range(NUM_JOINTS) if j not in self.joint_rings]
        if missing:
            raise AssertionError(f"no regressor ring for joints {missing}")
        regressor = np.zeros((NUM_JOINTS, self.n_vertices))
        for j, ids in self.joint_rings.items():
            regressor[j, ids] = 1.0 / ids.size
        return regressor


def _key_point_matrix(keys: Sequence[SectionKey]) -> np.ndarray:
    matrix = np.zeros((len(keys), len(POINT_INDEX)))
    for i, key in enumerate(keys):
        start, end, frac = key.point
        matrix[i, POINT_INDEX[start]] += 1.0 - frac
        matrix[i, POINT_INDEX[end]] += frac
    return matrix


def _natural_layout(seed: int) -> MeshLayout:
    chains = surface_chains(seed)
    keys = [k for c in chains for k in c.keys]
    builder = _LayoutBuilder(len(keys))
    first_key = 0
    for index, chain in enumerate(chains):
        builder.add_chain(index, chain, first_key)
        first_key += len(chain.keys)
    if builder.n_vertices != NUM_VERTICES:
        raise AssertionError(f"chains give {builder.n_vertices} vertices, SMPL has {NUM_VERTICES}")
    return MeshLayout(
        key_points=_key_point_matrix(keys),
        key_radii=np.array([k.radii for k in keys]),
        key_girth=np.array([GIRTH_GROUPS.index(k.girth) for k in keys]),
        centre=np.array(builder.centre),
        radius=np.array(builder.radius),
        dir_u=np.array(builder.dir_u),
        dir_w=np.array(builder.dir_w),
        weights=np.array(builder.weights),
        regressor=builder.regressor(),
        faces=np.concatenate(builder.faces),
        chain=np.array(builder.chain),
        chain_names=tuple(c.name for c in chains),
    )


# --------------------------------------------------------------------------- landmarks


@dataclass(frozen=True)
class _Landmark:
    """A vertex id smplx's VertexJointSelector reads (vertex_ids['smplh'] in smplx 0.1.28)."""

    ids: tuple[int, int]  # (left, right) vertex ids, or (midline id, -1)
    chain: str
    reference: str  # joint or tip the target is offset from
    offset: Vec3  # left-side offset of the target point (m)


_LANDMARKS: tuple[_Landmark, ...] = (
    _Landmark((332, -1), "trunk", "head", (0.0, 0.035, 0.10)),  # nose
    _Landmark((2800, 6260), "trunk", "head", (0.033, 0.065, 0.09)),  # eyes
    _Landmark((583, 4071), "trunk", "head", (0.08, 0.045, 0.0)),  # ears
    _Landmark((3216, 6617), "{s}_foot", "{s}_toe", (-0.02, -0.01, -0.005)),  # big toes
    _Landmark((3226, 6624), "{s}_foot", "{s}_toe", (0.035, -0.01, -0.03)),  # small toes
    _Landmark((3387, 6787), "{s}_foot", "{s}_heel", (0.0, -0.02, 0.01)),  # heels
    _Landmark((2746, 6191), "{s}_arm", "{s}_hand", (0.0, 0.0, 0.05)),  # thumbs
    _Landmark((2319, 5782), "{s}_arm", "{s}_fingertip", (-0.005, 0.0, 0.03)),  # index tips
    _Landmark((2445, 5905), "{s}_arm", "{s}_fingertip", (0.0, 0.0, 0.01)),  # middle tips
    _Landmark((2556, 6016), "{s}_arm", "{s}_fingertip", (-0.005, 0.0, -0.01)),  # ring tips
    _Landmark((2673, 6133), "{s}_arm", "{s}_fingertip", (-0.015, 0.0, -0.03)),  # pinky tips
)


def _landmark_order(layout: MeshLayout) -> np.ndarray:
    """A vertex order that puts the vertex nearest each landmark target at its smplx id.

    Left targets pick the nearest vertex of their chain; right ids get its mirror image.
    """
    params = neutral_params()
    vertices = layout.vertices(params)
    points = params.points()
    mirror_plane = 2.0 * PELVIS_POSITION[0]
    chosen: dict[int, int] = {}  # smplx vertex id -> natural vertex index
    for landmark in _LANDMARKS:
        left_id, right_id = landmark.ids
        side = "left" if right_id >= 0 else ""
        chain = layout.chain == layout.chain_names.index(landmark.chain.format(s=side))
        target = points[POINT_INDEX[landmark.reference.format(s=side)]] + landmark.offset
        left = _nearest(vertices, target, chain, chosen.values())
        chosen[left_id] = left
        if right_id >= 0:
            mirror = vertices[left] * (-1.0, 1.0, 1.0) + (mirror_plane, 0.0, 0.0)
            chosen[right_id] = _nearest(vertices, mirror, np.ones(NUM_VERTICES, bool), chosen.values())
    order = np.arange(NUM_VERTICES)
    position = np.arange(NUM_VERTICES)  # position[natural index] = new index
    for vertex_id, vertex in chosen.items():
        displaced, slot = order[vertex_id], position[vertex]
        order[vertex_id], order[slot] = vertex, displaced
        position[vertex], position[displaced] = vertex_id, slot
    return order


def _nearest(vertices: np.ndarray, target: np.ndarray, allowed: np.ndarray, taken: Iterable[int]) -> int:
    """Index of the allowed, not yet taken vertex nearest to ``target``."""
    allowed = allowed.copy()
    allowed[list(taken)] = False
    distance = np.where(allowed, np.linalg.norm(vertices - target, axis=1), np.inf)
    return int(np.argmin(distance))


def mesh_layout(seed: int) -> MeshLayout:
    """The mesh layout of ``seed``, its vertices renumbered so that smplx's landmark ids hit their targets."""
    layout = _natural_layout(seed)
    return layout.permuted(_landmark_order(layout))
