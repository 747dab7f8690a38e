"""SMPL skeleton through ``smplx.SMPL`` (the real library API, unmodified).

AMASS poses live in a z-up world (metres), so joints computed from an AMASS ``root_orient``
and ``trans`` are already z-up; the rest (T-pose) skeleton with identity root orientation is
in SMPL's canonical y-up frame and :func:`canonical_to_zup` turns it into the MuJoCo standing
frame (z-up, facing +x, left = +y).
"""

from __future__ import annotations

import contextlib
import logging
import pickle
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ergorl.smpl.skeleton import N_SMPL_JOINTS
from ergorl.errors import BodyModelError, DataFormatError
from ergorl.smpl.motion import BodyMotion

log = logging.getLogger(__name__)

# Canonical (y-up, facing +z, left +x) -> MuJoCo standing frame (z-up, facing +x, left +y).
CANONICAL_TO_ZUP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

MODEL_HELP = (
    "put SMPL_NEUTRAL.pkl (and SMPL_MALE.pkl, SMPL_FEMALE.pkl for gendered fits) from "
    "https://smpl.is.tue.mpg.de there, cleaned of chumpy with smplx's tools/clean_ch.py, "
    "or set body_model.smpl_dir: null to use the embedded stand-in"
)


# The SMPL forward pass runs on one intra-op thread: smplx's float32 einsums/matmuls (MKL GEMM,
# e.g. the 6890-vertex joint regression) split their sums by the thread count, so joints and rest
# bodies, and everything derived from them (the embedded dataset's poses, subject statures and
# masses, clips, retargeting, rollouts, risk), changed with --cores. On one thread the summation
# order depends on the shapes only. (float64 was tried: 2x slower, no better reproducibility.)
DTYPE = torch.float32
FORWARD_THREADS = 1


@contextlib.contextmanager
def _forward_threads(n: int = FORWARD_THREADS) -> Iterator[None]:
    """Pin torch's intra-op thread count for a block, restoring the caller's afterwards."""
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def canonical_to_zup(points: np.ndarray) -> np.ndarray:
    """Rotate points (..., 3) from SMPL's canonical frame into the z-up, facing +x frame."""
    return points @ CANONICAL_TO_ZUP.T


@dataclass(frozen=True)
class RestBody:
    """A subject's rest (T-pose) body in the canonical frame, from smplx."""

    joints: np.ndarray  # (24, 3)
    vertices: np.ndarray  # (6890, 3)

    @property
    def stature_m(self) -> float:
        """Vertex height span in the canonical (y-up) T-pose: floor to vertex of the head."""
        return float(np.ptp(self.vertices[:, 1]))


class SmplBodyModels:
    """Loads ``SMPL_{GENDER}.pkl`` from one directory on first use, one model per gender.

    Falls back to the neutral model (with a warning) when a gendered file is absent.
    """

    def __init__(self, smpl_dir: str | Path) -> None:
        self.smpl_dir = Path(smpl_dir)
        if not self.smpl_dir.is_dir():
            raise BodyModelError(f"SMPL model directory {self.smpl_dir} not found: {MODEL_HELP}")
        if not (self.smpl_dir / "SMPL_NEUTRAL.pkl").is_file():
            raise BodyModelError(f"{self.smpl_dir / 'SMPL_NEUTRAL.pkl'} not found: {MODEL_HELP}")
        self._models: dict[str, object] = {}

    def model_file(self, gender: str) -> Path:
        path = self.smpl_dir / f"SMPL_{gender.upper()}.pkl"
        if not path.is_file():
            log.warning("%s not found; using the neutral SMPL model for %s subjects", path, gender)
            path = self.smpl_dir / "SMPL_NEUTRAL.pkl"
        return path

    def get(self, gender: str):
        """The ``smplx.SMPL`` model for ``gender`` (16 betas when the file has 300 shape components)."""
        path = self.model_file(gender)
        key = path.name
        if key not in self._models:
            import smplx  # imported lazily: smplx pulls in torch at import time

            try:
                self._models[key] = smplx.SMPL(model_path=str(path), num_betas=16, batch_size=1, dtype=DTYPE).eval()
            except ModuleNotFoundError as exc:  # e.g. chumpy objects in an original pickle
                raise DataFormatError(path, f"pickle needs module {exc.name!r}", "clean it with smplx's tools/clean_ch.py") from exc
            except (pickle.UnpicklingError, EOFError, AttributeError, KeyError, ValueError, TypeError) as exc:
                raise DataFormatError(path, f"not a usable SMPL model pickle ({type(exc).__name__}: {exc})", MODEL_HELP) from exc
            log.info("loaded %s (%d betas)", path, self._models[key].num_betas)
        return self._models[key]

    def _betas(self, model, betas: np.ndarray, n: int) -> torch.Tensor:
        b = np.zeros(model.num_betas)
        k = min(model.num_betas, betas.size)
        b[:k] = betas[:k]
        return torch.as_tensor(np.repeat(b[None], n, axis=0), dtype=DTYPE)

    @torch.no_grad()
    def joints(self, motion: BodyMotion, chunk: int = 512) -> np.ndarray:
        """World positions (N, 24, 3) in metres of the SMPL joints of ``motion`` (z-up for AMASS).

        Hands (joints 22, 23) use zero hand-root rotations, as SMPL has no hand pose in AMASS.
        """
        model = self.get(motion.gender)
        out = []
        with _forward_threads():
            for start in range(0, motion.n_frames, chunk):
                sl = slice(start, min(start + chunk, motion.n_frames))
                n = sl.stop - sl.start
                body_pose = np.zeros((n, 69))
                body_pose[:, :63] = motion.pose_body[sl]
                result = model(
                    betas=self._betas(model, motion.betas, n),
                    global_orient=torch.as_tensor(motion.root_orient[sl], dtype=DTYPE),
                    body_pose=torch.as_tensor(body_pose, dtype=DTYPE),
                    transl=torch.as_tensor(motion.trans[sl], dtype=DTYPE),
                )
                out.append(result.joints[:, :N_SMPL_JOINTS].numpy().astype(np.float64))
        return np.concatenate(out)

    @torch.no_grad()
    def rest_body(self, betas: np.ndarray, gender: str) -> RestBody:
        """The T-pose body for these betas, canonical frame, zero translation."""
        model = self.get(gender)
        with _forward_threads():
            result = model(betas=self._betas(model, np.asarray(betas, dtype=float), 1))
        return RestBody(
            joints=result.joints[0, :N_SMPL_JOINTS].numpy().astype(np.float64),
            vertices=result.vertices[0].numpy().astype(np.float64),
        )
