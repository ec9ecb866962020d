"""The ground as a function of x: a piecewise-constant :class:`Terrain` and its bounds.

The ground is piecewise constant: ``heights[i]`` from ``edges[i]`` on (to the next edge),
``base`` before the first edge.  Units are the caller's (the stride maps use lengths in
l0, x measured as the maps measure it); ``Terrain.scaled`` converts.  Where a descending
foot meets it is model.terrain.touchdown's.

Bounds.  A terrain a robot of rest length l0 meets (``Terrain.check_bounds``, and
``Terrain.random_blocks`` before it draws anything): every ground height within
+-MAX_GROUND l0 of the datum (a few leg lengths: the steps and drops of a hopper's world,
not a cliff or a tower), every step x within +-MAX_EXTENT l0 of the start apex (some km),
every piece (a random block) at least MIN_PIECE l0 long (a small fraction of the leg),
at most MAX_STEPS steps (so the work is bounded: the profile, two points per step, is
published at every reset), a random terrain's seed within [0, MAX_SEED] (numpy's seeds
are unsigned 32-bit words).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Terrain",
    "MAX_EDGES",
    "MAX_GROUND",
    "MAX_EXTENT",
    "MIN_PIECE",
    "MAX_STEPS",
    "MAX_SEED",
    "MAX_FILE_BYTES",
    "BOUNDS",
]

#: the most edges any Terrain may hold (memory: 1e6 edges are ~16 MB)
MAX_EDGES = 1_000_000
#: bounds of a robot's terrain (module docstring), lengths in leg lengths l0
MAX_GROUND = 5.0  # |ground height|, l0 (1.375 m for the paper's l0 = 0.275 m)
MAX_EXTENT = 10_000.0  # |step x|, l0 (2.75 km)
MIN_PIECE = 0.01  # the shortest piece between two steps, l0 (2.75 mm)
MAX_STEPS = 20_000  # steps of one terrain
MAX_SEED = 2**32 - 1
#: the longest terrain file, bytes (MAX_STEPS steps written out in full take ~1 MB)
MAX_FILE_BYTES = 2_000_000
#: the bounds in words (error messages, docs)
BOUNDS = (
    f"heights within +-{MAX_GROUND:g} l0, step x within +-{MAX_EXTENT:g} l0, pieces at "
    f"least {MIN_PIECE:g} l0 long, at most {MAX_STEPS} steps, SEED in [0, {MAX_SEED}]"
)


def _length(value: float, leg_length: float, unit: str) -> str:
    """``value`` in the terrain's unit and in l0, for messages: '1.5 m (5.45 l0)'."""
    ratio = value / leg_length
    return f"{value:.6g}{unit}" + (f" ({ratio:.6g} l0)" if math.isfinite(ratio) else "")


def _beyond(
    what: str, value: float, bound: float, kind: str, leg_length: float, unit: str
) -> ValueError:
    """The error of ``what`` = ``value`` beyond the ``kind`` bound +-``bound`` l0."""
    return ValueError(
        f"terrain {what} {_length(value, leg_length, unit)} is beyond the {kind} "
        f"bound +-{bound:g} l0 = +-{bound * leg_length:.6g}{unit}"
    )


@dataclass(frozen=True)
class Terrain:
    """Piecewise-constant ground: ``heights[i]`` on [edges[i], edges[i+1]), ``base`` before
    edges[0].  edges strictly increasing, all values finite."""

    edges: np.ndarray
    heights: np.ndarray
    base: float = 0.0

    def __post_init__(self):
        edges = np.asarray(self.edges, dtype=float).reshape(-1)
        heights = np.asarray(self.heights, dtype=float).reshape(-1)
        if edges.shape != heights.shape:
            raise ValueError(f"terrain: {edges.size} edges but {heights.size} heights")
        if edges.size > MAX_EDGES:
            raise ValueError(f"terrain: {edges.size} steps, at most {MAX_EDGES}")
        if not (
            np.all(np.isfinite(edges)) and np.all(np.isfinite(heights)) and math.isfinite(self.base)
        ):
            bad = [v for v in (*edges, *heights, self.base) if not math.isfinite(v)][0]
            raise ValueError(f"terrain: every step x and height must be finite, got {float(bad)!r}")
        if edges.size > 1 and not np.all(np.diff(edges) > 0):
            k = int(np.flatnonzero(~(np.diff(edges) > 0))[0])
            raise ValueError(
                f"terrain: step x must increase, got {float(edges[k])!r} then "
                f"{float(edges[k + 1])!r}"
            )
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "heights", heights)
        object.__setattr__(self, "base", float(self.base))

    # --- construction ----------------------------------------------------------------
    @classmethod
    def flat(cls, height: float = 0.0) -> "Terrain":
        return cls(np.empty(0), np.empty(0), height)

    @classmethod
    def steps(cls, steps) -> "Terrain":
        """From [(x, height), ...]: the ground is at ``height`` from ``x`` on, 0 before the
        first step (the YAML form ``steps: [[x, height], ...]``)."""
        pairs = np.asarray(steps, dtype=float)
        if pairs.size == 0:
            return cls.flat()
        if pairs.ndim != 2 or pairs.shape[1] != 2:
            raise ValueError(
                f"terrain steps must be [x, height] pairs, got {np.asarray(steps).tolist()!r}"
            )
        return cls(pairs[:, 0], pairs[:, 1])

    @classmethod
    def random_blocks(
        cls,
        amplitude: float,
        block_length: float,
        length: float,
        seed: int,
        start: float = 0.0,
        leg_length: float = 1.0,
        unit: str = "",
    ) -> "Terrain":
        """Blocks of ``block_length`` from ``start`` over ``length``, each at a height drawn
        uniformly from [-amplitude, +amplitude] (seeded: numpy's default generator); flat
        (0) before ``start`` and after the last block.  The numbers are checked against
        the bounds (module docstring) for a leg of ``leg_length`` (the lengths' unit: 1 when
        they are in l0; ``unit`` names it in messages) before anything is drawn."""
        l0 = float(leg_length)
        for name, value in (
            ("amplitude", amplitude),
            ("block_length", block_length),
            ("length", length),
        ):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"terrain {name} must be finite and non-negative, got {value!r}")
        if not block_length > 0:
            raise ValueError(f"terrain block_length must be positive, got {block_length!r}")
        if not math.isfinite(start):
            raise ValueError(f"terrain start must be finite, got {start!r}")
        if not amplitude <= MAX_GROUND * l0:
            raise _beyond("amplitude", amplitude, MAX_GROUND, "ground height", l0, unit)
        if not block_length >= MIN_PIECE * l0:
            raise ValueError(
                f"terrain block_length must be at least {MIN_PIECE:g} l0 = "
                f"{MIN_PIECE * l0:.6g}{unit}, got {block_length:.6g}{unit}"
            )
        for name, value in (("start", start), ("start + length", start + length)):
            if not abs(value) <= MAX_EXTENT * l0:
                raise _beyond(name, value, MAX_EXTENT, "extent", l0, unit)
        if not (isinstance(seed, (int, np.integer)) and 0 <= seed <= MAX_SEED):
            raise ValueError(f"terrain seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
        n = int(math.ceil(length / block_length))
        if n + 1 > MAX_STEPS:
            raise ValueError(
                f"terrain: length {length:.6g}{unit} / block_length "
                f"{block_length:.6g}{unit} makes {n} blocks, at most {MAX_STEPS - 1}"
            )
        rng = np.random.default_rng(int(seed))
        return cls.blocks(rng.uniform(-amplitude, amplitude, n), block_length, start)

    @classmethod
    def blocks(cls, heights, block_length: float, start: float = 0.0) -> "Terrain":
        """Blocks of ``block_length`` from ``start``, block k at ``heights[k]``; 0 before
        ``start`` and after the last block (the geometry of every random block terrain)."""
        heights = np.asarray(heights, dtype=float).reshape(-1)
        edges = start + block_length * np.arange(heights.size + 1)
        return cls(edges, np.append(heights, 0.0))

    @classmethod
    def from_yaml(cls, path) -> "Terrain":
        """A YAML file ``steps: [[x, height], ...]`` (m), at most MAX_FILE_BYTES long."""
        import os

        import yaml

        try:
            size = os.stat(path).st_size
            if size > MAX_FILE_BYTES:
                raise ValueError(
                    f"terrain file {path}: {size} bytes, at most {MAX_FILE_BYTES} "
                    f"(a terrain has at most {MAX_STEPS} steps)"
                )
            with open(path) as f:
                doc = yaml.safe_load(f)
        except OSError as exc:
            raise ValueError(f"terrain file {path}: {exc.strerror or exc}") from None
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            raise ValueError(
                f"terrain file {path}: not YAML ({str(exc).splitlines()[0]})"
            ) from None
        if not (isinstance(doc, dict) and set(doc) == {"steps"} and isinstance(doc["steps"], list)):
            raise ValueError(
                f"terrain file {path}: expected a mapping with one key, steps: [[x, height], ...]"
            )
        try:
            return cls.steps(doc["steps"])
        except (TypeError, ValueError) as exc:
            raise ValueError(f"terrain file {path}: {exc}") from None

    @classmethod
    def from_profile(cls, points, name: str = "/slip/terrain") -> "Terrain":
        """The Terrain of a ground profile ((x, z), ...) as /slip/terrain draws it: a step
        where two consecutive points share their x.  ValueError (naming ``name``) if the
        points are not such a profile."""
        pts = [(float(x), float(z)) for x, z in points]
        if len(pts) < 2:
            raise ValueError(f"{name}: a profile needs at least 2 poses, got {len(pts)}")
        edges, heights = [], []
        for (x0, z0), (x1, z1) in zip(pts, pts[1:], strict=False):
            if x1 == x0:
                edges.append(x0)
                heights.append(z1)
            elif x1 < x0:
                raise ValueError(
                    f"{name}: x must not decrease along the profile, got {x0!r} then {x1!r}"
                )
            elif z1 != z0:
                raise ValueError(
                    f"{name}: a level piece must keep its height, got {z0!r} then "
                    f"{z1!r} between x = {x0!r} and {x1!r}"
                )
        return cls(np.array(edges), np.array(heights), pts[0][1])

    def check_bounds(self, leg_length: float = 1.0, unit: str = "") -> "Terrain":
        """This terrain, or ValueError with the first value beyond the bounds (module
        docstring) for a leg of ``leg_length`` (the terrain's unit; ``unit`` names it)."""
        l0 = float(leg_length)
        if self.edges.size > MAX_STEPS:
            raise ValueError(f"terrain: {self.edges.size} steps, at most {MAX_STEPS}")
        for k, (x, h) in enumerate(zip(self.edges.tolist(), self.heights.tolist(), strict=False)):
            if not abs(x) <= MAX_EXTENT * l0:
                raise _beyond(f"step {k + 1}: x =", x, MAX_EXTENT, "extent", l0, unit)
            if not abs(h) <= MAX_GROUND * l0:
                raise _beyond(
                    f"step {k + 1} (x = {x:.6g}{unit}): height",
                    h,
                    MAX_GROUND,
                    "ground height",
                    l0,
                    unit,
                )
        if not abs(self.base) <= MAX_GROUND * l0:
            raise _beyond("base height", self.base, MAX_GROUND, "ground height", l0, unit)
        if self.edges.size > 1:
            pieces = np.diff(self.edges)
            k = int(np.argmin(pieces))
            if not pieces[k] >= MIN_PIECE * l0 * (1 - 1e-12):  # decimal x rounded
                x0, x1 = self.edges[k], self.edges[k + 1]
                raise ValueError(
                    f"terrain steps {k + 1} and {k + 2} (x = {x0:.9g}{unit}, "
                    f"{x1:.9g}{unit}) are {pieces[k]:.6g}{unit} apart: "
                    f"pieces must be at least {MIN_PIECE:g} l0 = "
                    f"{MIN_PIECE * l0:.6g}{unit} long"
                )
        return self

    def scaled(self, factor: float) -> "Terrain":
        """Every length multiplied by ``factor`` (m -> l0: 1/l0)."""
        return Terrain(self.edges * factor, self.heights * factor, self.base * factor)

    def shifted(self, dx: float) -> "Terrain":
        """The same ground seen from an origin ``dx`` further along x."""
        return Terrain(self.edges - dx, self.heights, self.base)

    @property
    def is_flat(self) -> bool:
        return self.edges.size == 0 or bool(np.all(self.heights == self.base))

    # --- queries ---------------------------------------------------------------------
    def height(self, x):
        """Ground height at x (scalar or array)."""
        x = np.asarray(x, dtype=float)
        k = np.searchsorted(self.edges, x, side="right") - 1
        h = np.where(
            k >= 0, self.heights[np.clip(k, 0, None)] if self.edges.size else self.base, self.base
        )
        return float(h) if h.ndim == 0 else h
