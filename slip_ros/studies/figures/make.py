"""The figures by name: which exist, parsing a selection of them, and writing them."""

from __future__ import annotations

import time
from pathlib import Path

from .energy import energy_map, write_energy_csv
from .energy_plot import plot_energy
from .fig7 import plot_fig7
from .fixed_points import plot_fig2, plot_fig3
from .responses import RESPONSES, plot_response
from .settings import FigureSettings
from .table_ii import write_table_ii

__all__ = ["FIGURES", "parse_only", "make_figures"]

FIGURES = (
    "fig2",
    "fig3",
    "fig4",
    "fig5",
    "fig6",
    "fig7",
    "fig8",
    "fig9",
    "fig10",
    "table2",
    "energy",
)


def parse_only(text: str | None) -> list[str]:
    """'2,7,table2' or 'fig2,fig7' -> canonical names in FIGURES order; ValueError on unknown."""
    if text is None:
        return list(FIGURES)
    wanted = set()
    for item in (t.strip().lower() for t in text.split(",")):
        if not item:
            continue
        name = {"table": "table2", "tableii": "table2"}.get(item, item)
        if name.isdigit():
            name = f"fig{name}"
        if name not in FIGURES:
            raise ValueError(f"unknown figure {item!r} in --only; choose from {', '.join(FIGURES)}")
        wanted.add(name)
    if not wanted:
        raise ValueError("--only names no figure")
    return [f for f in FIGURES if f in wanted]


def make_figures(
    settings: FigureSettings, out_dir, only=None, log=None, progress=None
) -> list[Path]:
    """Write the selected figures into out_dir (created); returns the files written.

    log: optional callable(name, paths, seconds) called after each item; progress:
    optional callable(stage, done, total) while the energy figure plans ("energy") or
    builds a lookup table for a robot other than the shipped table's ("table").
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(FIGURES) if only is None else list(only)
    written: list[Path] = []
    for name in names:
        t0 = time.perf_counter()
        if name == "fig2":
            paths = [plot_fig2(settings, out / "fig2.png")]
        elif name == "fig3":
            paths = [plot_fig3(settings, out / "fig3.png")]
        elif name == "fig7":
            paths = [plot_fig7(settings, out / "fig7.png")]
        elif name in RESPONSES:
            paths = [plot_response(settings, RESPONSES[name], out / f"{name}.png")]
        elif name == "table2":
            paths = write_table_ii(settings.robot, out / "table2.csv", out / "table2.md")
        elif name == "energy":
            m = energy_map(settings, progress=progress)
            paths = [
                plot_energy(settings, out / "energy.png", m),
                write_energy_csv(m, out / "energy.csv"),
            ]
        else:
            raise ValueError(f"unknown figure {name!r}; choose from {', '.join(FIGURES)}")
        written += paths
        if log:
            log(name, paths, time.perf_counter() - t0)
    return written
