"""AMASS ``.npz`` loader for both release flavours.

* SMPL+H G (``*_poses.npz``): ``poses`` (N,156), ``trans``, ``betas`` (16,), ``dmpls``,
  0-d ``gender`` and 0-d ``mocap_framerate``.
* SMPL-X N (``*_stageii.npz``, written by MoSh++): ``poses`` (N,165), ``mocap_frame_rate``
  (other spelling), ``surface_model_type``, split pose keys and marker fields. Pickled fields
  such as ``markers_latent_vids`` are never unpickled: only the numeric keys we need are read,
  so the files load with ``allow_pickle=False``.

Both become one :class:`~ergorl.smpl.motion.BodyMotion`.
"""

from __future__ import annotations

import logging
import zipfile
from pathlib import Path

import numpy as np

from ergorl.errors import DataFormatError
from ergorl.smpl.motion import BodyMotion

log = logging.getLogger(__name__)

POSE_WIDTH = {"smplh": 156, "smplx": 165}
FRAME_RATE_KEYS = ("mocap_framerate", "mocap_frame_rate")
GENDERS = ("male", "female", "neutral")
N_BODY_POSE = 63  # SMPL joints 1..21, axis-angle


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise DataFormatError(path, "file not found", "check data.amass_root and the BABEL feat_p")
    if not zipfile.is_zipfile(path):  # before numpy, whose fallback reports a pickle instead
        raise DataFormatError(path, "not an .npz archive (no zip signature; an .npz is a zip of .npy arrays)",
                              "re-download or re-export the file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {key: value for key in npz.files if (value := _plain_array(npz, key)) is not None}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise DataFormatError(path, f"not a readable .npz archive ({exc})", "re-download or re-export the file") from exc


def _plain_array(npz: np.lib.npyio.NpzFile, key: str) -> np.ndarray | None:
    """The array under ``key``, or None for object arrays (e.g. ``markers_latent_vids``)
    that would need unpickling; those are never read."""
    try:
        return npz[key]
    except ValueError:
        return None


def _scalar(value: np.ndarray) -> object:
    item = value.item() if isinstance(value, np.ndarray) else value
    return item.decode() if isinstance(item, bytes) else item


def detect_flavour(arrays: dict[str, np.ndarray], path: Path) -> str:
    """``"smplx"`` or ``"smplh"`` from ``surface_model_type`` or, failing that, the pose width."""
    if "poses" not in arrays:
        raise DataFormatError(path, "missing key 'poses'", "an AMASS file needs poses, trans, betas, gender and a frame rate")
    width = arrays["poses"].shape[-1] if arrays["poses"].ndim == 2 else -1
    declared = str(_scalar(arrays["surface_model_type"])).lower() if "surface_model_type" in arrays else None
    if declared is not None and declared not in POSE_WIDTH:
        raise DataFormatError(path, f"unknown surface_model_type {declared!r}", "expected 'smplh' or 'smplx'")
    flavour = declared or next((name for name, w in POSE_WIDTH.items() if w == width), None)
    if flavour is None or width != POSE_WIDTH[flavour]:
        raise DataFormatError(
            path,
            f"'poses' has shape {arrays['poses'].shape}",
            f"expected (N,{POSE_WIDTH['smplh']}) for SMPL+H or (N,{POSE_WIDTH['smplx']}) for SMPL-X",
        )
    return flavour


def read_frame_rate(arrays: dict[str, np.ndarray], path: Path) -> float:
    """The source frame rate from ``mocap_framerate`` (SMPL+H) or ``mocap_frame_rate`` (SMPL-X)."""
    for key in FRAME_RATE_KEYS:
        if key in arrays:
            try:
                fps = float(_scalar(arrays[key]))
            except (TypeError, ValueError) as exc:
                raise DataFormatError(path, f"{key} is not a number", "store the capture rate in Hz") from exc
            if not np.isfinite(fps) or fps <= 0:
                raise DataFormatError(path, f"{key} = {fps} is not a positive frame rate", "store the capture rate in Hz")
            return fps
    raise DataFormatError(path, "missing frame rate (neither 'mocap_framerate' nor 'mocap_frame_rate')", "add the capture rate in Hz")


def read_gender(arrays: dict[str, np.ndarray], path: Path) -> str:
    if "gender" not in arrays:
        raise DataFormatError(path, "missing key 'gender'", "store 'male', 'female' or 'neutral'")
    gender = str(_scalar(arrays["gender"])).strip().lower()
    if gender not in GENDERS:
        raise DataFormatError(path, f"unknown gender {gender!r}", f"expected one of {GENDERS}")
    return gender


def _require(arrays: dict[str, np.ndarray], key: str, path: Path) -> np.ndarray:
    if key not in arrays:
        raise DataFormatError(path, f"missing key {key!r}", "an AMASS file needs poses, trans, betas, gender and a frame rate")
    return np.asarray(arrays[key], dtype=np.float64)


def _check_finite(name: str, value: np.ndarray, path: Path) -> None:
    bad = ~np.isfinite(value)
    if bad.any():
        frames = np.unique(np.nonzero(bad)[0])[:5].tolist() if value.ndim > 1 else []
        where = f" (first bad frames {frames})" if frames else ""
        raise DataFormatError(path, f"{name!r} contains NaN or inf{where}", "repair or drop the sequence")


def load_amass(path: str | Path) -> BodyMotion:
    """Load one AMASS sequence of either flavour into a :class:`BodyMotion`.

    Raises :class:`DataFormatError` naming the file and the problem: missing key, wrong shape,
    NaN/inf, zero length, unknown gender, missing or invalid frame rate.
    """
    path = Path(path)
    arrays = _read_npz(path)
    flavour = detect_flavour(arrays, path)
    poses = _require(arrays, "poses", path)
    trans = _require(arrays, "trans", path)
    betas = _require(arrays, "betas", path).reshape(-1)
    n = poses.shape[0]
    if n == 0:
        raise DataFormatError(path, "zero frames", "the sequence is empty; drop it from BABEL or re-export it")
    if trans.shape != (n, 3):
        raise DataFormatError(path, f"'trans' has shape {trans.shape}, expected ({n}, 3)", "poses and trans must have the same frames")
    if betas.size == 0:
        raise DataFormatError(path, "'betas' is empty", "AMASS stores 16 shape coefficients")
    for name, value in (("poses", poses), ("trans", trans), ("betas", betas)):
        _check_finite(name, value, path)
    extras = {}
    if "dmpls" in arrays:
        extras["dmpls"] = np.asarray(arrays["dmpls"])
    return BodyMotion(
        root_orient=poses[:, :3].copy(),
        pose_body=poses[:, 3 : 3 + N_BODY_POSE].copy(),
        trans=trans,
        betas=betas,
        gender=read_gender(arrays, path),
        fps=read_frame_rate(arrays, path),
        source=path,
        flavour=flavour,
        extras=extras,
    )


def save_amass(
    path: str | Path,
    root_orient: np.ndarray,
    pose_body: np.ndarray,
    trans: np.ndarray,
    betas: np.ndarray,
    gender: str,
    fps: float,
    flavour: str,
    rng: np.random.Generator | None = None,
) -> Path:
    """Write a sequence exactly as the AMASS release of ``flavour`` stores it.

    SMPL+H: ``poses`` (N,156), ``trans``, ``betas``, ``dmpls`` (N,8), 0-d ``gender`` and
    ``mocap_framerate``. SMPL-X (MoSh++ ``stageii``): ``poses`` (N,165) plus the split pose keys,
    ``mocap_frame_rate``, ``mocap_time_length``, ``surface_model_type``, ``num_betas`` and latent
    marker fields (``markers_latent_vids`` is a pickled dict, as in the real files). Hands, jaw
    and eyes are at rest.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = trans.shape[0]
    body = np.concatenate([root_orient, pose_body], axis=1)
    if flavour == "smplh":
        np.savez(path, trans=trans, gender=np.array(gender), mocap_framerate=np.array(float(fps)),
                 betas=betas, dmpls=np.zeros((n, 8)), poses=np.concatenate([body, np.zeros((n, 90))], axis=1))
        return path
    if flavour != "smplx":
        raise ValueError(f"unknown AMASS flavour {flavour!r}")
    rng = rng or np.random.default_rng(0)
    n_markers = 8
    poses = np.concatenate([body, np.zeros((n, 3 + 6 + 90))], axis=1)
    np.savez(
        path,
        gender=np.array(gender), surface_model_type=np.array("smplx"), mocap_frame_rate=np.array(float(fps)),
        mocap_time_length=np.array(n / fps), markers_latent=rng.normal(scale=0.3, size=(n_markers, 3)),
        latent_labels=np.array([f"M{i:02d}" for i in range(n_markers)]),
        markers_latent_vids=np.array({f"M{i:02d}": int(v) for i, v in enumerate(rng.integers(0, 10475, n_markers))}, dtype=object),
        trans=trans, poses=poses, betas=betas, num_betas=np.array(betas.size),
        root_orient=poses[:, :3], pose_body=poses[:, 3:66], pose_jaw=poses[:, 66:69],
        pose_eye=poses[:, 69:75], pose_hand=poses[:, 75:],
    )
    return path
