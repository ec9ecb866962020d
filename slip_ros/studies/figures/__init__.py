"""Reproductions of the paper's Figs. 2-10 (PNG) and Table II (CSV, Markdown), and the
energy figure (energy.png, energy.csv): Fig. 7's question with the thrust as a third input.

Every figure is computed from the model (numerical stride map; Table II also from the
analytic stance approximation) for a given robot; the paper's own values only appear
where the paper printed them (Table II's "paper" column).  One module per figure or job:
settings (what they are computed for), canvas (the Agg figure), fixed_points (Figs. 2,
3), fig7 and behavior_plot (the behaviour map), responses (Figs. 4-6, 8-10), table_ii,
energy and energy_plot (the energy figure), make (the figures by name).

Conventions: SI on the axes (m, m/s, deg), angles from the vertical, positive = foot
ahead in +x; second touchdown by the mirror rule gamma_td,2 = -gamma_lo,1.

The names below are imported when first used, so that a drawing module (behavior_plot,
which `slip-ros analyze` draws its map with) imports without the figure jobs.
"""

from __future__ import annotations

from ...lazy import lazy_exports

__all__ = ["FIGURES", "FigureSettings", "check_energy", "make_figures", "parse_only"]

#: each name of __all__ -> the module of this package holding it
_LAZY = {
    "FIGURES": "make",
    "make_figures": "make",
    "parse_only": "make",
    "check_energy": "energy",
    "FigureSettings": "settings",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
