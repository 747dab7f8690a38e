"""Zero-moment point (ZMP) planning of a walk's centre of mass with the linear inverted pendulum.

A walk is dynamically feasible only if the ZMP (the centre of pressure the floor must supply)
stays inside the support: under the stance sole in single support, moving from the trailing to
the leading foot in double support. :func:`lipm_com` plans the horizontal COM for a given ZMP
reference with the cart-table model (Kajita et al. 2003), ``zmp = com - (h / g) com''``, as one
sparse least-squares problem over the whole motion (ZMP tracking plus a small jerk penalty, the
ends pinned to the reference): the offline, non-causal counterpart of ZMP preview control.
:func:`multibody_zmp` is the ZMP of point masses (the body segments and the carried load), which
the walk planner uses to correct the cart-table plan for the limbs' own motion (Kajita's
two-stage scheme).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve

GRAVITY = 9.81  # m/s^2
JERK_WEIGHT = 1e-6  # (m / (m/s^3))^2: ZMP error of 1 cm costs as much as a COM jerk of 10 m/s^3
END_WEIGHT = 1e3  # pins the first and last COM to the reference ZMP (standing)


def _difference(n: int, order: int) -> sparse.csr_matrix:
    """(n - order, n) forward-difference operator of ``order``."""
    coefficients = {2: [1.0, -2.0, 1.0], 3: [-1.0, 3.0, -3.0, 1.0]}[order]
    return sparse.diags(coefficients, list(range(order + 1)), shape=(n - order, n), format="csr")


def lipm_com(zmp_reference: np.ndarray, dt: float, com_height: np.ndarray | float,
             jerk_weight: float = JERK_WEIGHT) -> np.ndarray:
    """Horizontal COM (N, 2) on a uniform grid of step ``dt`` whose cart-table ZMP tracks
    ``zmp_reference`` (N, 2); ``com_height`` (N,) or scalar, metres above the floor.

    Minimises ``sum |com_k - c_k com''_k - zmp_k|^2 + jerk_weight sum |com'''|^2`` (central
    differences, ``c = h / g``) with the first and last COM pinned to the reference.
    """
    p = np.asarray(zmp_reference, dtype=float)
    n = p.shape[0]
    if n < 8:
        raise ValueError(f"need at least 8 grid points, got {n}")
    c = np.broadcast_to(np.asarray(com_height, dtype=float), (n,)) / GRAVITY
    interior = sparse.eye(n, format="csr")[1:-1]
    zmp = interior - sparse.diags(c[1:-1] / dt**2) @ _difference(n, 2)
    jerk = _difference(n, 3) / dt**3
    ends = sparse.csr_matrix(([END_WEIGHT, END_WEIGHT], ([0, 1], [0, n - 1])), shape=(2, n))
    lhs = zmp.T @ zmp + jerk_weight * (jerk.T @ jerk) + ends.T @ ends
    rhs = zmp.T @ p[1:-1] + ends.T @ (END_WEIGHT * p[[0, -1]])
    return np.column_stack([spsolve(lhs.tocsc(), rhs[:, d]) for d in range(2)])


def cart_table_zmp(com: np.ndarray, dt: float, com_height: np.ndarray | float) -> np.ndarray:
    """ZMP (N, 2) of the cart-table model for a horizontal COM (N, 2) on a grid of step ``dt``."""
    c = np.broadcast_to(np.asarray(com_height, dtype=float), (com.shape[0],)) / GRAVITY
    return com - c[:, None] * np.gradient(np.gradient(com, dt, axis=0), dt, axis=0)


def multibody_zmp(points: np.ndarray, masses: np.ndarray, dt: float) -> np.ndarray:
    """ZMP (N, 2) of point masses ``masses`` (P,) moving along ``points`` (N, P, 3) on a grid of
    step ``dt`` (segment rotational inertia neglected): ``sum m ((z'' + g) x - x'' z) / sum m (z'' + g)``."""
    acc = np.gradient(np.gradient(points, dt, axis=0), dt, axis=0)
    vertical = masses * (acc[..., 2] + GRAVITY)  # (N, P)
    numerator = (np.einsum("np,npd->nd", vertical, points[..., :2])
                 - np.einsum("p,npd,np->nd", masses, acc[..., :2], points[..., 2]))
    return numerator / vertical.sum(axis=1, keepdims=True)
