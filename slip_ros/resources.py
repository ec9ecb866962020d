"""Locate the package's own data files (config/: parameter YAML, lookup tables).

Search order, the same in every install mode:
1. ``share/slip_ros/config`` from the ament index (colcon build, also --symlink-install);
2. ``config/`` inside the installed Python package (pip install from a wheel or sdist);
3. ``config/`` beside the package source (pip install -e, or a plain source checkout).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["config_dirs", "config_file", "DEFAULT_TABLE", "DEFAULT_PARAMS"]

DEFAULT_TABLE = "paper_robot_table.npz"
DEFAULT_PARAMS = "slip.yaml"


def config_dirs() -> list[Path]:
    """Existing candidate config directories, in search order."""
    dirs: list[Path] = []
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import (
                PackageNotFoundError,
                get_package_share_directory,
            )

            try:
                dirs.append(Path(get_package_share_directory("slip_ros")) / "config")
            except PackageNotFoundError:
                pass
        except ImportError:
            pass
    here = Path(__file__).resolve().parent
    dirs += [here / "config", here.parent / "config"]
    return [d for d in dirs if d.is_dir()]


def config_file(name: str) -> Path:
    """Path of a shipped data file; FileNotFoundError naming every place searched."""
    searched = config_dirs()
    for d in searched:
        if (d / name).is_file():
            return d / name
    where = ", ".join(str(d) for d in searched) or "no config directory found"
    raise FileNotFoundError(f"slip_ros data file {name!r} not found (searched: {where})")
