"""Clip selection: BABEL labels -> the paper's activity categories -> fixed-length windows.

Categories are declared in config (``selection.categories``): each names BABEL ``act_cat``
values and/or substrings of ``proc_label``/``raw_label`` (BABEL has no ``reach`` category).
A window of ``clip_frames`` frames belongs to the category whose labels cover the largest
fraction of its frames, if that fraction reaches ``min_coverage``; a category may also require
that the window overlaps at least one label of a ``must_include`` set (e.g. a turn).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ergorl.data.babel import BabelLabel


@dataclass(frozen=True)
class LabelMatcher:
    """Matches BABEL labels by exact ``act_cat`` or case-insensitive label substrings."""

    act_cat: frozenset[str] = frozenset()
    substrings: tuple[str, ...] = ()

    @classmethod
    def from_config(cls, spec: dict | None) -> "LabelMatcher":
        spec = spec or {}
        return cls(frozenset(spec.get("act_cat", [])), tuple(s.lower() for s in spec.get("labels", [])))

    def __bool__(self) -> bool:
        return bool(self.act_cat or self.substrings)

    def matches(self, label: BabelLabel) -> bool:
        if self.act_cat.intersection(label.act_cat):
            return True
        text = f"{label.proc_label} {label.raw_label}".lower()
        return any(s in text for s in self.substrings)


@dataclass(frozen=True)
class Category:
    name: str
    match: LabelMatcher
    must_include: LabelMatcher = field(default_factory=LabelMatcher)


@dataclass(frozen=True)
class Window:
    start_frame: int
    category: str
    coverage: float


def categories_from_config(spec: dict[str, dict]) -> list[Category]:
    """Build categories from ``selection.categories`` of the config."""
    return [
        Category(name, LabelMatcher.from_config(item), LabelMatcher.from_config(item.get("must_include")))
        for name, item in spec.items()
    ]


def frame_mask(labels: tuple[BabelLabel, ...], matcher: LabelMatcher, n_frames: int, fps: float) -> np.ndarray:
    """Boolean (n_frames,) mask of frames inside any matching label (BABEL: start_t <= n/fps < end_t)."""
    t = np.arange(n_frames) / fps
    mask = np.zeros(n_frames, dtype=bool)
    for label in labels:
        if matcher.matches(label):
            mask |= (t >= label.start_t) & (t < label.end_t)
    return mask


def frame_actions(labels: tuple[BabelLabel, ...], n_frames: int, fps: float) -> np.ndarray:
    """Per-frame ``proc_label`` string (latest-starting covering label wins; '' if unlabelled)."""
    t = np.arange(n_frames) / fps
    out = np.full(n_frames, "", dtype=object)
    for label in labels:  # sorted by start_t, so later labels overwrite earlier ones
        out[(t >= label.start_t) & (t < label.end_t)] = label.proc_label
    return out.astype(str)


def select_windows(
    labels: tuple[BabelLabel, ...],
    categories: list[Category],
    n_frames: int,
    fps: float,
    clip_frames: int,
    stride: int,
    min_coverage: float,
) -> list[Window]:
    """Fixed-length windows (start every ``stride`` frames) assigned to their best category."""
    masks = {c.name: frame_mask(labels, c.match, n_frames, fps) for c in categories}
    required = {c.name: frame_mask(labels, c.must_include, n_frames, fps) for c in categories if c.must_include}
    windows = []
    for start in range(0, n_frames - clip_frames + 1, stride):
        stop = start + clip_frames
        best, best_cov = None, 0.0
        for category in categories:
            if category.name in required and not required[category.name][start:stop].any():
                continue
            coverage = float(masks[category.name][start:stop].mean())
            if coverage > best_cov:
                best, best_cov = category.name, coverage
        if best is not None and best_cov >= min_coverage:
            windows.append(Window(start, best, best_cov))
    return windows
