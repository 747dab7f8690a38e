"""Per-episode random streams: one :class:`numpy.random.SeedSequence` from the run's seed, the
clip id and an index, so that an episode's randomness does not depend on the order (or the
process) in which clips are handled."""

from __future__ import annotations

import zlib

import numpy as np


def episode_seed(seed: int, clip_id: str, index: int) -> np.random.SeedSequence:
    """The seed sequence of entropy ``[seed, crc32(clip_id), index]`` (``index``: the scene or
    episode number, or a stream id that keeps one use apart from another)."""
    return np.random.SeedSequence([seed, zlib.crc32(clip_id.encode()), index])
