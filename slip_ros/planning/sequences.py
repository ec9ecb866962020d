"""A behaviour's state: its sequence of stride rules and how far it has got.

Each behaviour (planning.behaviors, which plans the strides) opens with a few stride
rules and settles into a steady one (``SEQUENCES``); :class:`SequencerState` holds the
behaviour in force, its parameters and the strides planned for its energy form, and says
which rule the coming stride follows.  A request while an opening sequence is under way
is refused (:func:`busy_reason`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

__all__ = [
    "ENERGY_BEHAVIORS",
    "SEQUENCES",
    "SequencerState",
    "busy_reason",
    "describe_behavior",
]

#: energy behaviours: always planned with the thrust
ENERGY_BEHAVIORS = ("speed", "height", "hold_energy")

#: behaviour -> (rules of its first strides, behaviour that follows)
SEQUENCES = {
    "run": ((), "run"),
    "passive": ((), "passive"),
    "jump": (("jump", "mirror"), "run"),
    "clear_obstacle": (("clear_obstacle", "mirror"), "run"),
    "reverse": (("reverse",), "run"),
    "shuttle": (("reverse",), "shuttle_mirror"),
    "target": (("target",), "run"),
    "speed": (("energy",), "run"),
    "height": (("energy",), "run"),
    "hold_energy": ((), "hold_energy"),
    "shuttle_turn": ((), "shuttle_turn"),
}
#: the energy forms of the paper's behaviours: the parameter that selects them (> 0)
_ENERGY_FORMS = {"jump": "jump_height", "reverse": "reverse_speed", "shuttle": "shuttle_speed"}
_STEADY = {
    "run": "run",
    "passive": "mirror",
    "shuttle_mirror": "mirror",
    "hold_energy": "hold_energy",
    "shuttle_turn": "turn",
}


def describe_behavior(name: str, state: "SequencerState | None" = None) -> str:
    if state is not None and state.energy_form:
        tail = {"jump": " up and back"}.get(name, "")
        after = {"shuttle": "shuttle turns", "hold_energy": "hold_energy every stride"}.get(
            name, "run"
        )
        n = len(state.plan)
        strides = (
            f"{n} energy stride{'s' if n != 1 else ''}" if state.expanded else "energy strides"
        )
        return after if name == "hold_energy" else f"{strides}{tail} -> {after}"
    rules, after = SEQUENCES[name]
    after = "shuttle (mirror rule)" if after == "shuttle_mirror" else after
    return (" -> ".join(rules) + f" -> {after}") if rules else f"{name} every stride"


@dataclass(frozen=True)
class SequencerState:
    """The behaviour in force (as requested or as reverted to) and how far it has got."""

    behavior: str = "run"
    index: int = 0  # stride number within the behaviour
    obstacle_height: float = 0.1  # m
    target_speed: float = 0.0  # m/s (target, speed)
    target_height: float = 0.0  # m (height)
    jump_height: float = 0.0  # m; > 0: the jump's energy form
    reverse_speed: float = 0.0  # m/s; > 0: the reverse's energy form
    shuttle_speed: float = 0.0  # m/s; > 0: the shuttle's energy form
    u_max: float = 0.0  # |thrust| limit of the energy strides (fraction of l0)
    max_strides: int = 30  # strides a leg of an energy form may take at most
    energy_height: float = math.nan  # m: hold_energy's level, z + v^2/2g (set at its first stride)
    shuttle_height: float = math.nan  # m: the apex height of the shuttle's turns
    #: rad per sqrt(g l0) of speed error (planning.policies); > 0: run by Raibert's rule (blind)
    raibert_gain: float = 0.0
    reference_speed: float = math.nan  # m/s: the speed raibert (blind) and run, hold_energy
    # over a known terrain return to: the first apex's
    reference_angle: float = math.nan  # rad: the fixed-point angle of that reference apex
    plan: tuple = ()  # the energy strides still to come (EnergyPlan)
    expanded: bool = False  # True once the energy form has been planned

    @property
    def energy_form(self) -> bool:
        """True for a behaviour planned with the thrust (its energy form)."""
        if self.behavior in ENERGY_BEHAVIORS:
            return True
        parameter = _ENERGY_FORMS.get(self.behavior)
        return parameter is not None and getattr(self, parameter) > 0

    @property
    def label(self) -> str:
        """The behaviour a stride of this state belongs to (published on /slip/behavior)."""
        return "shuttle" if self.behavior in ("shuttle_mirror", "shuttle_turn") else self.behavior

    @property
    def in_sequence(self) -> bool:
        """True while the coming stride is one of a behaviour's opening strides."""
        return self.behavior not in _STEADY

    @property
    def steady_label(self) -> str:
        """The behaviour this state settles into once its opening strides are done."""
        behavior = self.behavior
        while behavior not in _STEADY:
            behavior = SEQUENCES[behavior][1]
        return "shuttle" if behavior in ("shuttle_mirror", "shuttle_turn") else behavior

    def remaining(self) -> tuple[str, ...]:
        """The rules of the opening strides still to come (empty when steady)."""
        if not self.in_sequence:
            return ()
        if self.energy_form:
            return ("energy",) * len(self.plan) if self.expanded else ("energy",)
        return SEQUENCES[self.behavior][0][self.index :]

    def rule(self) -> str:
        """The stride rule of this state: a table behaviour, 'mirror', 'energy' (a planned
        stride with thrust) or 'hold_energy'."""
        if self.behavior in _STEADY:
            return _STEADY[self.behavior]
        if self.energy_form:
            return "energy"
        return SEQUENCES[self.behavior][0][self.index]

    def advanced(self) -> "SequencerState":
        """The state for the stride after this one."""
        if self.behavior in _STEADY:
            return self
        if self.energy_form:
            if len(self.plan) > 1:
                return replace(self, plan=self.plan[1:], index=self.index + 1)
            after = "shuttle_turn" if self.behavior == "shuttle" else "run"
            return replace(self, behavior=after, index=0, plan=(), expanded=False)
        rules, after = SEQUENCES[self.behavior]
        if self.index + 1 < len(rules):
            return replace(self, index=self.index + 1)
        return replace(self, behavior=after, index=0)


def busy_reason(state: SequencerState) -> str | None:
    """Why no new behaviour can be requested in ``state`` (a sequence under way), or None."""
    rest = state.remaining()
    if not rest:
        return None
    n = len(rest)
    strides = f"{n} more stride{'s' if n > 1 else ''}"
    return (
        f"the {state.label} sequence is under way: {strides} ({', '.join(rest)}) before it "
        f"settles into {state.steady_label}; ask again after {'those' if n > 1 else 'that'} "
        f"stride{'s' if n > 1 else ''}"
    )
