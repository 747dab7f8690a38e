"""Records shared by the data layer: one body-motion record for every AMASS flavour."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class BodyMotion:
    """SMPL body motion of one sequence, independent of the AMASS flavour it came from.

    Rotations are axis-angle in radians; ``trans`` is the root translation in metres in
    AMASS's z-up world. Hand, jaw and eye poses are dropped: the study uses the 22-joint body.
    """

    root_orient: np.ndarray  # (N, 3)
    pose_body: np.ndarray  # (N, 63): SMPL joints 1..21
    trans: np.ndarray  # (N, 3)
    betas: np.ndarray  # (B,), B = 16 for AMASS
    gender: str  # "male" | "female" | "neutral"
    fps: float
    source: Path
    flavour: str  # "smplh" | "smplx"
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # e.g. dmpls

    @property
    def n_frames(self) -> int:
        return int(self.trans.shape[0])

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps

    def slice(self, start: int, stop: int) -> "BodyMotion":
        """Frames ``start:stop`` as a new record (same subject, rate and source)."""
        return BodyMotion(
            root_orient=self.root_orient[start:stop],
            pose_body=self.pose_body[start:stop],
            trans=self.trans[start:stop],
            betas=self.betas,
            gender=self.gender,
            fps=self.fps,
            source=self.source,
            flavour=self.flavour,
        )
