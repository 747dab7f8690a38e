"""A deterministic, format-faithful stand-in for the licensed SMPL body-model files.

The real ``SMPL_{NEUTRAL,MALE,FEMALE}.pkl`` files cannot be redistributed, so this module
generates plain-numpy pickles with the same keys, shapes and conventions that the real,
unmodified ``smplx.SMPL`` (0.1.28) loads exactly as it loads the originals:

* 6890 vertices, 24 joints, SMPL's kinematic tree and joint order, canonical frame
  (y-up, facing +z, subject's left = +x, metres), T-pose rest posture;
* ``shapedirs`` with 300 components (so smplx keeps 16 betas), of which 0..15 are a
  physically meaningful, linear shape space and 16..299 are zero;
* ``posedirs`` with 207 (= 9 * 23) components, all zero (no pose correctives);
* a ``J_regressor`` that reproduces the designed skeleton exactly, for every shape.

How the body is built
---------------------
The surface is a set of *chains* of elliptical cross-sections (trunk from crotch to crown,
legs, feet, arms). Every cross-section (a *key*) is centred on a point that is an affine
function of the skeleton -- a joint, a *tip* (a vector hung on a joint, e.g. the crown or
the toe), or a fixed fraction between two such points -- and its semi-axes are template
radii times a girth factor of the key's girth group. Rings of vertices interpolate between
keys, so every vertex is linear in (bone vectors, tip vectors, girth factors).

A shape component (or a gender profile) is a :class:`Deformation`: relative changes of bone
lengths, of the lateral extent of bones (shoulder / hip width) and of girth. Because a
deformation is linear and vertices are linear in the parameters,
``shapedirs[:, :, k] = vertices(component k at 1) - vertices(0)`` is exact.

The regressor of each joint is the uniform mean of a full ring of vertices centred on that
joint, which stays centred on the joint for any girth, so ``J_regressor @ v_shaped`` equals
the designed skeleton under every shape.

Modules: the template skeleton (:mod:`.standin_skeleton`), shape and gender spaces
(:mod:`.standin_shapes`), surface chains (:mod:`.standin_surface`), the mesh layout
(:mod:`.standin_mesh`); this module assembles the model dict and writes the pickles.
"""

from __future__ import annotations

import logging
import pickle
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ergorl.embedded.standin_mesh import NUM_VERTICES, mesh_layout
from ergorl.embedded.standin_shapes import GENDERS, SHAPE_COMPONENTS, check_gender, deformed, gender_params
from ergorl.embedded.standin_skeleton import NUM_JOINTS
from ergorl.smpl.skeleton import SMPL_PARENTS

__all__ = ["GENDERS", "SHAPE_SPACE_DIM", "POSE_BASIS_DIM", "build_standin_model", "model_filename",
           "write_smpl_standin"]

log = logging.getLogger(__name__)

SHAPE_SPACE_DIM = 300  # smplx caps num_betas at 10 when shapedirs has fewer components
POSE_BASIS_DIM = 9 * (NUM_JOINTS - 1)
ROOT_PARENT = 4294967295  # uint32(-1): the root's parent entry in the original kintree_table
PICKLE_PROTOCOL = 4


def _kintree_table() -> np.ndarray:
    parents = np.array(SMPL_PARENTS, dtype=np.int64)
    parents[0] = ROOT_PARENT
    return np.stack([parents, np.arange(NUM_JOINTS, dtype=np.int64)])


def build_standin_model(gender: str = "neutral", seed: int = 0) -> dict[str, np.ndarray]:
    """The stand-in SMPL model of ``gender`` as the plain-numpy dict the real pickle holds.

    Keys: ``v_template`` (6890, 3), ``shapedirs`` (6890, 3, 300), ``posedirs`` (6890, 3, 207),
    ``J_regressor`` (24, 6890), ``weights`` (6890, 24), ``kintree_table`` (2, 24), ``f`` (F, 3).
    ``seed`` sets a small, left/right-symmetric variation of the cross-section radii.
    """
    layout = mesh_layout(seed)
    base = gender_params(gender)
    v_template = layout.vertices(base)
    shapedirs = np.zeros((NUM_VERTICES, 3, SHAPE_SPACE_DIM), dtype=np.float32)
    for k, component in enumerate(SHAPE_COMPONENTS):
        shapedirs[:, :, k] = layout.vertices(deformed(base, component)) - v_template
    return {
        "v_template": v_template,
        "shapedirs": shapedirs,
        "posedirs": np.zeros((NUM_VERTICES, 3, POSE_BASIS_DIM), dtype=np.float32),
        "J_regressor": layout.regressor,
        "weights": layout.weights,
        "kintree_table": _kintree_table(),
        "f": layout.faces.astype(np.uint32),
    }


def model_filename(gender: str) -> str:
    """``SMPL_{GENDER}.pkl``, the name smplx.SMPL looks for in a model directory."""
    return f"SMPL_{check_gender(gender).upper()}.pkl"


def write_smpl_standin(out_dir: str | Path, genders: Sequence[str] = GENDERS, seed: int = 0) -> list[Path]:
    """Write SMPL_NEUTRAL.pkl / SMPL_MALE.pkl / SMPL_FEMALE.pkl into out_dir; return the paths.

    The files are byte-identical for the same ``seed``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for gender in genders:
        started = time.perf_counter()
        path = out / model_filename(gender)
        with path.open("wb") as f:
            pickle.dump(build_standin_model(gender, seed), f, protocol=PICKLE_PROTOCOL)
        log.info("wrote SMPL stand-in %s (%.1f MB, %.2f s)", path,
                 path.stat().st_size / 1e6, time.perf_counter() - started)
        paths.append(path)
    return paths
