"""The lookup table's file: an ``.npz`` archive of its arrays and a JSON metadata string.

File format (``.npz``, format name ``slip_ros.lookup_table``, version 2): arrays
``speeds``, ``heights`` (non-dim), ``angles`` (rad), ``next_speed``, ``liftoff_angle``,
``friction_ratio``, ``min_length`` (l0; shape (n_speed, n_height, n_angle), NaN exactly
where the stride fails), ``thrusts`` (the thrust axis, fraction of l0) and
``thrust_next_speed`` (shape (n_speed, n_height, n_angle, n_thrust): the next apex speed
with those thrusts, NaN where the stride fails; the energy planning's predictor),
``<behaviour>_angle``, ``<behaviour>_friction_ok``, ``<behaviour>_ground_ok`` for
run/jump/reverse (shape (n_speed, n_height)), and ``metadata``: a JSON string with
format, version, robot (SI), relative_stiffness, cof, grid description and generator
(package version).  Version 1 (without ``min_length``) is refused with that reason:
rebuild it with ``slip-ros table build``.

:func:`read_table_file` reads and checks a file, :func:`write_table_file` writes one; the
table itself (its robot, its queries) is :class:`slip_ros.planning.table.LookupTable`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..model.robot import MAX_THRUST

__all__ = [
    "FORMAT",
    "VERSION",
    "TABLE_BEHAVIORS",
    "GRID_ARRAYS",
    "MAP_ARRAYS",
    "read_table_file",
    "write_table_file",
]

FORMAT = "slip_ros.lookup_table"
VERSION = 2
#: the behaviours a table holds per grid point
TABLE_BEHAVIORS = ("run", "jump", "reverse")
#: the grid axes: speed, height (non-dim), touchdown angle (rad)
GRID_ARRAYS = ("speeds", "heights", "angles")
#: the maps over the grid (shape (n_speed, n_height, n_angle))
MAP_ARRAYS = ("next_speed", "liftoff_angle", "friction_ratio", "min_length")


def write_table_file(path, meta: dict, arrays: dict) -> Path:
    """Write the table's ``arrays`` (name -> array) and ``meta`` (JSON) to ``path``."""
    path = Path(path)
    with open(path, "wb") as fh:
        np.savez_compressed(fh, metadata=np.array(json.dumps(meta)), **arrays)
    return path


def read_table_file(path) -> tuple[dict, list, dict, dict, np.ndarray]:
    """Read and check a table file: (metadata, [speeds, heights, angles], maps (MAP_ARRAYS
    and thrust_next_speed), entries (behaviour -> angle, friction_ok, ground_ok), thrusts).
    ValueError saying what is wrong (FileNotFoundError for a missing file); the robot in
    the metadata is the caller's to check."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"lookup table {path} is a directory, not a table file (.npz)")
    if not path.is_file():
        raise FileNotFoundError(f"lookup table {path} does not exist")
    try:
        with open(path, "rb") as fh:
            magic = fh.read(4)
    except OSError as exc:
        raise ValueError(f"lookup table {path} cannot be read: {exc.strerror or exc}") from None
    if magic != b"PK\x03\x04":  # an .npz file is a zip archive of .npy arrays
        raise ValueError(
            f"{path} is not a lookup table: not an .npz file (a zip archive of arrays, "
            "as `slip-ros table build` writes)"
        )
    try:
        data = np.load(path, allow_pickle=False)
        files = set(data.files)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is refused with its cause
        raise ValueError(f"lookup table {path} is not a readable .npz file: {exc}") from None
    if "metadata" not in files:
        raise ValueError(f"lookup table {path}: missing field 'metadata'")
    try:
        meta = json.loads(str(data["metadata"]))
    except json.JSONDecodeError as exc:
        raise ValueError(f"lookup table {path}: metadata is not JSON ({exc})") from None
    if meta.get("format") != FORMAT:
        raise ValueError(f"lookup table {path}: format {meta.get('format')!r} is not {FORMAT!r}")
    if meta.get("version") == 1:
        raise ValueError(
            f"lookup table {path}: version 1 not supported: it lacks the leg length at "
            f"maximum compression (min_length) the thrust planning needs (this slip_ros "
            f"reads version {VERSION}); rebuild it with `slip-ros table build`"
        )
    if meta.get("version") != VERSION:
        raise ValueError(
            f"lookup table {path}: version {meta.get('version')!r} not supported "
            f"(this slip_ros reads version {VERSION}); rebuild it with `slip-ros table build`"
        )
    for key in ("robot", "relative_stiffness", "cof", "grid", "generator"):
        if key not in meta:
            raise ValueError(f"lookup table {path}: metadata lacks field {key!r}")
    needed = (
        list(GRID_ARRAYS)
        + list(MAP_ARRAYS)
        + ["thrusts", "thrust_next_speed"]
        + [f"{b}_{k}" for b in TABLE_BEHAVIORS for k in ("angle", "friction_ok", "ground_ok")]
    )
    for key in needed:
        if key not in files:
            raise ValueError(f"lookup table {path}: missing field {key!r}")
    grids = [np.asarray(data[k], dtype=float) for k in GRID_ARRAYS]
    for k, g in zip(GRID_ARRAYS, grids, strict=True):
        if g.ndim != 1 or g.size < 2 or not np.all(np.isfinite(g)) or not np.all(np.diff(g) > 0):
            raise ValueError(f"lookup table {path}: grid {k!r} must be finite and increasing")
    shape = tuple(g.size for g in grids)
    maps = {k: np.asarray(data[k], dtype=float) for k in MAP_ARRAYS}
    for k, m in maps.items():
        if m.shape != shape:
            raise ValueError(f"lookup table {path}: {k!r} has shape {m.shape}, grid needs {shape}")
        if np.isinf(m).any():
            raise ValueError(f"lookup table {path}: {k!r} holds infinite values")
    valid = np.isfinite(maps["next_speed"])
    for k, m in maps.items():
        if not np.array_equal(np.isfinite(m), valid):
            raise ValueError(f"lookup table {path}: {k!r} has NaN where the stride succeeded")
    if not valid.any():
        raise ValueError(f"lookup table {path}: no successful stride in the table")
    with np.errstate(invalid="ignore"):
        bad = valid & ~((maps["min_length"] > 0) & (maps["min_length"] <= 1))
    if bad.any():
        raise ValueError(
            f"lookup table {path}: 'min_length' must lie in (0, 1] leg lengths, got "
            f"{float(maps['min_length'][bad].flat[0])!r}"
        )
    thrusts = np.asarray(data["thrusts"], dtype=float)
    if not (
        thrusts.ndim == 1
        and thrusts.size >= 1
        and np.all(np.isfinite(thrusts))
        and np.all(thrusts != 0)
        and np.all(np.abs(thrusts) <= MAX_THRUST)
        and np.all(np.diff(thrusts) > 0)
    ):
        raise ValueError(
            f"lookup table {path}: grid 'thrusts' must be non-zero, increasing and within "
            f"+-{MAX_THRUST:g}"
        )
    tmap = np.asarray(data["thrust_next_speed"], dtype=float)
    if tmap.shape != shape + (thrusts.size,):
        raise ValueError(
            f"lookup table {path}: 'thrust_next_speed' has shape {tmap.shape}, grid needs "
            f"{shape + (thrusts.size,)}"
        )
    if np.isinf(tmap).any():
        raise ValueError(f"lookup table {path}: 'thrust_next_speed' holds infinite values")
    maps["thrust_next_speed"] = tmap
    entries = {}
    for b in TABLE_BEHAVIORS:
        angle = np.asarray(data[f"{b}_angle"], dtype=float)
        if angle.shape != shape[:2]:
            raise ValueError(
                f"lookup table {path}: {b}_angle has shape {angle.shape}, needs {shape[:2]}"
            )
        entries[b] = {
            "angle": angle,
            "friction_ok": np.asarray(data[f"{b}_friction_ok"], dtype=bool),
            "ground_ok": np.asarray(data[f"{b}_ground_ok"], dtype=bool),
        }
    return meta, grids, maps, entries, thrusts
