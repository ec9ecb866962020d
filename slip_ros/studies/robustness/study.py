"""Monte Carlo robustness study: how long each touchdown policy keeps the hopper running
on random terrain, under pushes and with noisy state and actuation (issue 11, section 3).

Every run starts at the same apex (default 1.0 m/s, 0.35 m for the paper's robot) and
takes up to S strides on the batch stride map (``model.batch.stride_batch``), all runs of
all configurations of one stride index in one vectorised call.  A run ends at its first
fault: any stride outcome other than OK (stumble, including a foot meeting a step's
face, slip beyond the friction cone, fall, ...), or, for the table policies, an apex
(as the policy is given it) outside the lookup table's grid.

Units: non-dimensional inside (lengths / l0, speeds / sqrt(g l0), energy / (m g l0),
angles in rad from the vertical, + = foot ahead); SI in :class:`Row` and every output.

Disturbances (swept one at a time, the others off):

* terrain: per run its own random blocks of equal length L (default 0.5 l0: shorter than
  the stride of ~1.12 l0, so consecutive touchdowns meet independent heights, the
  "frequent ground changes" of Wu & Geyer 2013), each at a height drawn uniformly from
  [-A, +A] (A the amplitude, a fraction of l0); flat (0) before x = 0, where the first
  apex is.  The ground at x is ``A * U[run, floor(x / L)]`` with U ~ uniform(-1, 1) drawn
  once from the seed (common random numbers: every policy and amplitude sees the same
  pattern).  Where the foot lands is :func:`touchdown_blocks` (the same rule as
  ``model.terrain.touchdown_ground``: the foot meeting a step's face is a stumble).
  ``terrain="levels"`` instead gives stride n the flat ground A * U[run, n] (the ground
  changes between strides, never in the foot's way: the setting of Wu & Geyer 2013);
* pushes: after the apex at which the policy chose its touchdown angle (and thrust), with
  probability PUSH_RATE per stride, a velocity change of the given size in a uniformly
  random direction of the sagittal plane.  The stride is then taken from the apex of the
  new ballistic arc with the angle already chosen; the policy sees the result at the
  next apex;
* noise: Gaussian, seeded, on the apex the policy is given (speed and height; its x is
  exact) and on the touchdown angle applied; level 1 is NOISE_UNIT (0.02 m/s, 2 mm,
  0.5 deg standard deviations), a level scales all three.

Policies (the touchdown angle gamma is limited to the table's angle range, +-50 deg):

* ``fixed``: the start apex's 1st-order fixed-point angle (exact, from the stride map), held;
* ``mirror``: gamma_td = -gamma_lo of the stride before (the paper's 2nd-order rule);
* ``raibert``: gamma = gamma* + k (v - v_ref), gamma* the start's fixed-point angle, k =
  RAIBERT_GAIN (tuned on this study's disturbances, see the README);
* ``retraction`` (blind, Seyfarth et al. 2003): swing-leg retraction, the leg at
  gamma(t) = gamma_apex - omega t after the apex (mirrored running in -x; held at the angle
  limit), omega = RETRACTION_RATE, gamma_apex the angle whose flat-ground contact from the
  start apex is at the fixed-point angle (tuned, see RETRACTION_RATE).  The
  touchdown is the foot's first contact with the ground under it (retraction_touchdown:
  a step down comes later at a steeper angle, a step up earlier at a flatter one), the
  stride then stride_batch's from the apex at the angle of that contact (flight is
  ballistic and the leg massless: only the angle at contact matters).  Noise on the
  angle shifts gamma_apex; after a push the clock starts at the new arc's apex;
* ``table`` (angle only): the touchdown angle whose next apex speed is v_ref, computed on
  the lookup table's grid points from its stored next-speed map (the root nearest the
  vertical, linear along the angle axis) and interpolated bilinearly over the apex
  (speed, height above the ground): a deadbeat speed controller.  It cannot change the
  energy, so the apex height follows the ground;
* ``table_thrust`` (angle + thrust): per stride the target apex (v_ref, y_ref) above a
  reference ground; the angle from the table's grid (the next-speed map with the thrust,
  a quadratic in the thrust through the table's thrust axis -0.05, 0, +0.05, with the
  thrust of the closed form below), interpolated over (speed, height, target height), and
  the thrust that restores the target energy,
  u = l_min - 1 + sqrt((1 - l_min)^2 + 2 dE / R), l_min the table's leg length at maximum
  compression interpolated at the chosen angle, dE the energy to restore (planning/energy.py),
  |u| <= max_thrust (saturated there).

Terrain knowledge (table policies only; the others use no height):

* known: the policy has the terrain (as a planner subscribed to it would).  It plans with
  the apex height above the ground where its foot will land, and places the foot: among
  the blocks near the landing point and small angle offsets it takes the touchdown that
  lands on a block's top at least FOOT_MARGIN from its edges with the smallest change of
  the planned angle.  ``table_thrust`` sets its target apex y_ref above the highest ground
  within LOOKAHEAD ahead of the apex (so the next foot has the clearance of the start apex
  over any block it may meet);
  On the levels terrain there are no faces to avoid: it plans on the stride's level, and
  table_thrust aims above the highest of the next LEVELS_AHEAD levels;
* blind: it uses the apex height above the ground of its last stance (the start's
  ground at first); ``table_thrust`` aims at the start apex height over the start's
  ground (it knows the height of the ground it stood on from its own stance), i.e. it
  holds the start's energy.  (Aiming y_ref above the last stance's ground instead
  passes every ground change into the energy: measured, it fails from 15 % l0 on the
  levels terrain where this survives 20 %.)

Model limits: the terrain is checked only for the descending foot (touchdown) -- the body
and the swinging leg after liftoff pass through higher blocks; the stance runs on the
level piece the foot landed on (the SLIP is invariant under a vertical translation).
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..model.batch import stride_batch
from ..model.outcome import Outcome
from ..model.push import push_arc
from ..model.robot import PAPER_ROBOT, Robot
from ..model.terrain import BlockTerrains, touchdown_blocks
from ..planning.foothold import ANGLE_LIMIT, FOOT_MARGIN, LOOKAHEAD
from ..planning.policies import (FAULT_LABELS as POLICY_FAULTS, FAULT_NO_ANGLE, FAULT_OUTSIDE_TABLE,
                                 HEIGHT_POLICIES, POLICIES, RAIBERT_GAIN, RETRACTION_APEX,
                                 RETRACTION_GAIN, RETRACTION_RATE, Apexes, Reference, TablePolicies,
                                 batch_policy, reference_angle, retraction_angle,
                                 retraction_touchdown)
from ..planning.table import LookupTable

__all__ = ["POLICIES", "VARIANTS", "StudySettings", "Row", "BlockTerrains",
           "touchdown_blocks", "TablePolicies", "Study", "run_study", "run_parallel", "write_outputs",
           "plot_survival", "format_table", "study_json", "settings_dict", "write_csv", "disturbance",
           "NOISE_UNIT", "PUSH_RATE", "RAIBERT_GAIN", "FOOT_MARGIN", "LOOKAHEAD", "DEFAULT_AMPLITUDES",
           "DEFAULT_PUSHES", "DEFAULT_NOISE", "DEFAULT_BLOCK_LENGTH", "FAULT_OUTSIDE_TABLE", "FAULT_NO_ANGLE",
           "FAULT_STEP_FACE", "FAULT_LABELS", "ANGLE_LIMIT", "CSV_COLUMNS", "TERRAINS", "LEVELS_AHEAD",
           "RETRACTION_RATE", "RETRACTION_APEX", "retraction_angle", "retraction_touchdown"]

#: (policy, terrain known): the policies without a height input have only the blind form
VARIANTS = (("fixed", False), ("mirror", False), ("raibert", False), ("table", True), ("table", False),
            ("table_thrust", True), ("table_thrust", False), ("retraction", False))
DEFAULT_AMPLITUDES = (0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
DEFAULT_PUSHES = (0.1, 0.2, 0.3, 0.5)          # m/s
DEFAULT_NOISE = (0.5, 1.0, 2.0, 4.0)           # levels of NOISE_UNIT
DEFAULT_BLOCK_LENGTH = 0.5                     # l0
#: standard deviations at noise level 1: apex speed (m/s), apex height (m), touchdown angle (rad)
NOISE_UNIT = (0.02, 0.002, math.radians(0.5))
#: probability of a push per stride
PUSH_RATE = 0.1
#: terrain kinds: random blocks along x (step faces in the foot's way), or a new random level
#: per stride (no faces: the ground changes between strides, as in Wu & Geyer 2013)
TERRAINS = ("blocks", "levels")
#: levels terrain, table_thrust known: target apex above the highest of this many next levels
LEVELS_AHEAD = 3
#: fault codes beyond the stride outcomes
FAULT_STEP_FACE = 102          # a stumble: the descending foot meets a step's face
FAULT_LABELS = {**{int(o): o.label for o in Outcome}, **POLICY_FAULTS, FAULT_STEP_FACE: "step_face"}


# --- settings and results ---------------------------------------------------------------

@dataclass(frozen=True)
class StudySettings:
    """What the study runs (SI at the interface: m/s, m; amplitudes and block length in l0)."""

    robot: Robot = PAPER_ROBOT
    speed: float = 1.0                       # start apex and v_ref, m/s
    height: float = 0.35                     # start apex and y_ref, m
    runs: int = 200
    strides: int = 1000
    amplitudes: tuple = DEFAULT_AMPLITUDES   # fractions of l0
    pushes: tuple = DEFAULT_PUSHES           # m/s
    noise: tuple = DEFAULT_NOISE             # levels of NOISE_UNIT
    block_length: float = DEFAULT_BLOCK_LENGTH
    terrain: str = "blocks"                  # "blocks" or "levels" (TERRAINS)
    seed: int = 0
    raibert_gain: float = RAIBERT_GAIN
    retraction_rate: float = RETRACTION_RATE  # rad per sqrt(l0/g)
    #: leg angle at the apex (rad); None: the one whose flat-ground touchdown from the start
    #: apex is its fixed-point angle gamma* (gamma* + omega t_fall)
    retraction_apex: float | None = RETRACTION_APEX
    #: speed feedback on the apex angle, rad per sqrt(g l0) (0: pure retraction)
    retraction_gain: float = RETRACTION_GAIN
    variants: tuple = VARIANTS

    def configs(self) -> list:
        """(sweep, policy, terrain_known, amplitude, push, noise) of every configuration: the
        terrain sweep for every variant; the push and noise sweeps (flat ground, where known
        and blind coincide) for the known form of the table policies and the others."""
        out = []
        for a in self.amplitudes:
            out += [("terrain", p, k, float(a), 0.0, 0.0) for p, k in self.variants]
        flat = [(p, k) for p, k in self.variants if k or p not in ("table", "table_thrust")
                or (p, True) not in self.variants]
        for s in self.pushes:
            out += [("push", p, k, 0.0, float(s), 0.0) for p, k in flat]
        for n in self.noise:
            out += [("noise", p, k, 0.0, 0.0, float(n)) for p, k in flat]
        return out


@dataclass
class Row:
    """One configuration's result (SI; amplitude a fraction of l0)."""

    sweep: str
    policy: str
    terrain_known: bool
    amplitude: float
    push: float                 # m/s
    noise: float                # level of NOISE_UNIT
    runs: int
    strides: int
    survival: float             # fraction of runs with no fault in all strides
    median_strides: float       # strides completed before the first fault (strides if none)
    speed_error: float          # m/s RMS of apex speed - v_ref over the surviving strides
    energy_drift: float         # J, RMS over runs of the apex energy change (datum z = 0) to the last apex
    faults: dict = field(default_factory=dict)   # first-fault label -> runs
    strides_done: int = 0       # strides simulated over all runs (the faulting ones included)

    def json_row(self) -> dict:
        return {"policy": self.policy, "terrain_known": self.terrain_known, "amplitude": self.amplitude,
                "survival": self.survival, "median_strides": self.median_strides,
                "speed_error": _finite(self.speed_error), "sweep": self.sweep, "push": self.push,
                "noise": self.noise, "energy_drift": _finite(self.energy_drift), "runs": self.runs,
                "strides": self.strides, "faults": self.faults, "strides_done": self.strides_done}


def _finite(x):
    return float(x) if math.isfinite(x) else None


# --- the study --------------------------------------------------------------------------

class Study:
    """All configurations' runs as lanes of one vectorised simulation."""

    def __init__(self, settings: StudySettings, table: LookupTable, configs: list | None = None):
        s = self.settings = settings
        r = s.robot
        self.R, self.cof = r.R, r.cof
        self.vs, self.l0 = r.velocity_scale, r.leg_length
        self.v_ref, self.y_ref = s.speed / self.vs, s.height / self.l0
        try:
            self.gamma0 = reference_angle(self.v_ref, self.y_ref, self.R)
        except ValueError:
            raise ValueError(f"the start apex ({s.speed:g} m/s, {s.height:g} m) has no 1st-order "
                             "fixed point") from None
        self.tables = TablePolicies(table, self.v_ref, r.max_thrust)
        reference = Reference(angle=self.gamma0, speed=self.v_ref, height=self.y_ref,
                              raibert_gain=s.raibert_gain, retraction_rate=s.retraction_rate,
                              retraction_apex=s.retraction_apex,
                              retraction_gain=s.retraction_gain, tables=self.tables)
        self.policies = {name: batch_policy(name, reference) for name in POLICIES}
        self.retraction = self.policies["retraction"]
        # retraction: by default the apex angle whose flat-ground touchdown from the start is gamma0
        self.omega, self.gamma_apex = self.retraction.omega, self.retraction.gamma_apex
        if not self.tables.inside(self.v_ref, self.y_ref):
            raise ValueError(f"the start apex ({s.speed:g} m/s, {s.height:g} m) is outside the lookup table's grid")
        self.configs = s.configs() if configs is None else configs
        if s.terrain not in TERRAINS:
            raise ValueError(f"terrain {s.terrain!r} is not one of {', '.join(TERRAINS)}")
        self.levels = s.terrain == "levels"
        # levels: "block" k is the level of stride k (block length 1 in stride units)
        self.terrains = BlockTerrains(s.runs, 1.0 if self.levels else s.block_length, s.seed)
        self.terrains.ensure(s.strides + LEVELS_AHEAD + 2 if self.levels else 10.0)
        self._stride = 0

    # per-stride random numbers: the same for every configuration (common random numbers)
    def _draws(self, stride: int):
        rng = np.random.default_rng([self.settings.seed, 11, stride])
        return rng.standard_normal((self.settings.runs, 3)), rng.random((self.settings.runs, 2))

    def run(self, progress=None, trace=None) -> list[Row]:
        """Every configuration's runs; progress(stride, strides, lanes alive, lanes);
        trace(dict) after every stride with the live lanes' apex (x, Y, v: after a push),
        angle, thrust, ground, fault code (-1: none) and next apex (NaN where none)."""
        s = self.settings
        n_cfg = len(self.configs)
        lanes = n_cfg * s.runs
        cfg = np.repeat(np.arange(n_cfg), s.runs)
        run = np.tile(np.arange(s.runs), n_cfg)
        pol = np.array([POLICIES.index(c[1]) for c in self.configs])[cfg]
        known = np.array([c[2] for c in self.configs])[cfg]
        amp = np.array([c[3] for c in self.configs])[cfg]
        push = np.array([c[4] for c in self.configs])[cfg] / self.vs
        noise = np.array([c[5] for c in self.configs])[cfg]
        # lane state (world datum z = 0, x from the start apex)
        st = dict(lane=np.arange(lanes), x=np.zeros(lanes), Y=np.full(lanes, self.y_ref),
                  v=np.full(lanes, self.v_ref), G=np.zeros(lanes), glo=np.full(lanes, -self.gamma0))
        E0 = self.y_ref + 0.5 * self.v_ref ** 2
        done = np.zeros(lanes, dtype=np.int64)          # strides completed
        fault = np.full(lanes, -1, dtype=np.int64)
        sq = np.zeros(lanes)                              # sum of squared speed errors over apexes
        energy = np.full(lanes, E0)                       # apex energy at the last apex
        sig = np.asarray(NOISE_UNIT) / np.array([self.vs, self.l0, 1.0])
        for k in range(s.strides):
            lane = st["lane"]
            if lane.size == 0:
                break
            z, w = self._draws(k)
            self._stride = k
            rl = run[lane]
            nz = noise[lane][:, None] * sig[None, :] * z[rl]
            ov, oY = st["v"] + nz[:, 0], st["Y"] + nz[:, 1]
            gamma, u, pfault = self._policies(lane, pol[lane], known[lane], amp[lane], rl, st, ov, oY)
            gamma = np.clip(gamma + nz[:, 2], -ANGLE_LIMIT, ANGLE_LIMIT)
            # a push after the apex: the stride from the new arc's apex
            v, Y, x = st["v"], st["Y"], st["x"]
            pushed = (push[lane] > 0) & (w[rl, 0] < PUSH_RATE)
            if pushed.any():
                th = 2.0 * math.pi * w[rl, 1]
                dvx, dvz = push[lane] * np.cos(th), push[lane] * np.sin(th)
                xa, ya, va, _ = push_arc(x, Y, v, 0.0, dvx, dvz)
                v, Y, x = (np.where(pushed, a, b) for a, b in ((va, v), (ya, Y), (xa, x)))
            retr = pol[lane] == POLICIES.index("retraction")
            on_terrain = (amp[lane] > 0) & ~retr
            G = np.zeros(lane.size)
            if on_terrain.any() and self.levels:      # a level per stride: the flat stride on it
                t = np.flatnonzero(on_terrain)
                G[t] = self.terrains.level(rl[t], amp[lane][t], np.full(t.size, k))
                G[t[Y[t] - G[t] <= np.cos(gamma[t])]] = np.nan      # too low for the leg: a stumble
            elif on_terrain.any():
                t = np.flatnonzero(on_terrain)
                self.terrains.ensure(float(np.max(x[t])) + 20.0)
                G[t], _ = touchdown_blocks(self.terrains, rl[t], amp[lane][t], x[t], Y[t], v[t], gamma[t])
            r_out = None
            if retr.any():                             # the retracting leg's first contact
                t = np.flatnonzero(retr)
                gamma[t], G[t], r_out = self._retraction(rl[t], amp[lane][t], x[t], Y[t], v[t], gamma[t], k)
            stumble = ~np.isfinite(G) & (pfault < 0)
            ok_in = (pfault < 0) & ~stumble & (Y - G > 0)
            code = np.where(pfault >= 0, pfault, np.where(stumble, int(Outcome.STUMBLE), -1))
            if stumble.any() and not self.levels:    # above the ground under the foot at the apex: a step's face
                t = np.flatnonzero(stumble)
                under = self.terrains.height(rl[t], amp[lane][t], x[t] + np.sin(gamma[t]))
                code[t[(Y[t] - np.cos(gamma[t]) > under) & ~retr[t]]] = FAULT_STEP_FACE
            if r_out is not None:
                t = np.flatnonzero(retr)
                code[t[r_out == 2]] = FAULT_STEP_FACE
            nxt = {}
            idx = np.flatnonzero(ok_in)
            if idx.size:
                b = stride_batch(v[idx], Y[idx], gamma[idx], self.R, self.cof, u[idx], ground=G[idx])
                code[idx] = np.where(b.outcome == Outcome.OK, -1, b.outcome)
                nxt = dict(v=b.apex_speed, Y=b.apex_height, x=x[idx] + b.apex_x, glo=b.liftoff_angle)
            code[~ok_in & (code < 0)] = int(Outcome.STUMBLE)
            alive = code < 0
            if trace is not None:
                full = {key: np.full(lane.size, np.nan) for key in ("v", "Y", "x")}
                for key in full:
                    if idx.size:
                        full[key][idx] = nxt[key]
                trace(dict(stride=k, lane=lane, run=rl, x=x, Y=Y, v=v, gamma=gamma, thrust=u, ground=G,
                           code=code, pushed=pushed, next_v=full["v"], next_Y=full["Y"], next_x=full["x"]))
            dead = lane[~alive]
            fault[dead] = code[~alive]
            # survivors: the new apex
            keep = np.flatnonzero(alive)
            pos = np.searchsorted(idx, keep)
            new = {"lane": lane[keep], "G": G[keep]}
            for key in ("v", "Y", "x", "glo"):
                new[key] = nxt[key][pos] if keep.size else np.empty(0)
            st = new
            lk = st["lane"]
            done[lk] += 1
            sq[lk] += (st["v"] - self.v_ref) ** 2
            energy[lk] = st["Y"] + 0.5 * st["v"] ** 2
            if progress:
                progress(k + 1, s.strides, lk.size, lanes)
        return self._rows(cfg, done, fault, sq, energy, E0)

    def _policies(self, lane, pol, known, amp, rl, st, ov, oY):
        """Touchdown angle (retraction: at the apex), thrust and policy fault (-1: none) of
        every live lane, each policy given the apexes as measured (ov, oY) and, for the
        policies with a height input and the terrain known, the terrain."""
        n = lane.size
        gamma = np.full(n, self.gamma0)
        u = np.zeros(n)
        pfault = np.full(n, -1, dtype=np.int64)
        for i, name in enumerate(POLICIES):
            sel = np.flatnonzero(pol == i)
            if sel.size == 0:
                continue
            groups = [(sel, None)]
            if name in HEIGHT_POLICIES:          # blind, then known (flat ground: as blind)
                on = known[sel] & (amp[sel] > 0)
                groups = [(sel[~on], None), (sel[on], "known")]
            for part, how in groups:
                if part.size == 0:
                    continue
                apexes = self._apexes(part, st, ov, oY, rl, amp, how)
                gamma[part], u[part], pfault[part] = self.policies[name](apexes)
        return gamma, u, pfault

    def _apexes(self, part, st, ov, oY, rl, amp, how) -> Apexes:
        """The apexes of lanes ``part`` as the policies are given them; ``how`` "known":
        with this stride's terrain (levels: its level and the highest of the next
        LEVELS_AHEAD; blocks: the lanes' blocks)."""
        apexes = Apexes(ov[part], oY[part], st["x"][part], st["glo"][part], st["G"][part])
        if how is None:
            return apexes
        T, r, a = self.terrains, rl[part], amp[part]
        if self.levels:
            k = np.full(part.size, self._stride)
            ahead = np.max([T.level(r, a, k + j) for j in range(LEVELS_AHEAD)], axis=0)
            return replace(apexes, level=T.level(r, a, k), level_ahead=ahead)
        return replace(apexes, ground=T.ground(r, a))

    def _retraction(self, r, a, x, Y, v, gamma_apex, k):
        """Touchdown angle, ground and outcome (retraction_touchdown's) of retracting legs
        from the apex (x, Y, v) with the apex angle gamma_apex, on this stride's ground."""
        T = self.terrains
        if self.levels:
            lev = T.level(r, a, np.full(r.size, k))
            ground = lambda i, fx: lev[i]                                       # noqa: E731
            low = lev
        else:
            self.terrains.ensure(float(np.max(x)) + 20.0)
            ground = lambda i, fx: T.height(r[i], a[i], fx)                      # noqa: E731
            low = -a
        return self.retraction.touchdown(ground, low, x, Y, v, gamma_apex)

    def _rows(self, cfg, done, fault, sq, energy, E0) -> list[Row]:
        s = self.settings
        r = s.robot
        ej = r.mass * r.gravity * r.leg_length
        rows = []
        for c, (sweep, p, kn, a, pu, nz) in enumerate(self.configs):
            sel = cfg == c
            d, f = done[sel], fault[sel]
            total = int(d.sum())
            faults = {}
            for code in np.unique(f[f >= 0]):
                faults[FAULT_LABELS[int(code)]] = int(np.count_nonzero(f == code))
            rows.append(Row(sweep=sweep, policy=p, terrain_known=bool(kn), amplitude=a, push=pu, noise=nz,
                            runs=s.runs, strides=s.strides, survival=float(np.mean(f < 0)),
                            median_strides=float(np.median(d)),
                            speed_error=float(math.sqrt(sq[sel].sum() / total) * self.vs) if total else math.nan,
                            energy_drift=float(math.sqrt(np.mean((energy[sel] - E0) ** 2)) * ej),
                            faults=faults, strides_done=int(d.sum() + np.count_nonzero(f >= 0))))
        return rows


def run_study(settings: StudySettings, table: LookupTable, progress=None) -> list[Row]:
    return Study(settings, table).run(progress)


# --- several processes ------------------------------------------------------------------

def _worker(settings, table, configs, queue, index):
    try:
        def progress(k, total, alive, lanes):
            queue.put(("progress", index, k, alive))
        rows = Study(settings, table, configs).run(progress)
        queue.put(("done", index, rows))
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        queue.put(("error", index, f"{type(exc).__name__}: {exc}"))


def run_parallel(settings: StudySettings, table: LookupTable, jobs: int = 1, progress=None) -> list[Row]:
    """The study with its configurations dealt over ``jobs`` processes (fork).  The
    results do not depend on jobs: every random number is drawn from (seed, run, stride).
    progress(done, total, alive): strides done summed over the processes."""
    configs = settings.configs()
    jobs = max(1, min(int(jobs), len(configs)))
    if jobs == 1:
        def one(k, total, alive, lanes):
            if progress:
                progress(k, total, alive)
        return Study(settings, table, configs).run(one)
    import multiprocessing as mp
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    parts = [configs[j::jobs] for j in range(jobs)]
    procs = [ctx.Process(target=_worker, args=(settings, table, part, queue, j), daemon=True)
             for j, part in enumerate(parts)]
    for p in procs:
        p.start()
    done = [0] * jobs
    alive = [len(part) * settings.runs for part in parts]
    results = [None] * jobs
    try:
        while any(r is None for r in results):
            try:
                kind, j, *payload = queue.get(timeout=5.0)
            except Exception:  # noqa: BLE001 - queue.Empty: is every process still there?
                dead = [j for j, p in enumerate(procs) if not p.is_alive() and results[j] is None]
                if dead:
                    raise RuntimeError(f"study process {dead[0]} ended without a result "
                                       f"(exit code {procs[dead[0]].exitcode})") from None
                continue
            if kind == "error":
                raise RuntimeError(f"study process {j}: {payload[0]}")
            if kind == "done":
                results[j] = payload[0]
                done[j] = settings.strides
                alive[j] = 0
            else:
                done[j], alive[j] = payload
            if progress:
                progress(sum(done), jobs * settings.strides, sum(alive))
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
            p.join()
    order = {c: i for i, c in enumerate(configs)}
    rows = [r for part in results for r in part]
    return sorted(rows, key=lambda r: order[(r.sweep, r.policy, r.terrain_known, r.amplitude, r.push, r.noise)])


# --- outputs ------------------------------------------------------------------------------

CSV_COLUMNS = ("sweep", "policy", "terrain_known", "amplitude", "push", "noise", "runs", "strides", "survival",
               "median_strides", "speed_error", "energy_drift", "faults")
_SWEEP_TITLE = {"terrain": "terrain amplitude", "push": "push", "noise": "noise level"}


def disturbance(row: Row) -> float:
    return {"terrain": row.amplitude, "push": row.push, "noise": row.noise}[row.sweep]


def _disturbance_text(row: Row) -> str:
    if row.sweep == "terrain":
        return f"+-{100 * row.amplitude:g} % l0"
    if row.sweep == "push":
        return f"{row.push:g} m/s"
    return f"x{row.noise:g}"


def _variant(row: Row) -> str:
    if row.policy in ("table", "table_thrust"):
        return f"{row.policy} ({'known' if row.terrain_known else 'blind'})"
    return row.policy


def format_table(rows: list[Row]) -> str:
    """The per-configuration table: survival, median strides to the first fault, speed
    error (m/s RMS over the surviving strides), energy drift (J RMS), first faults."""
    head = (f"{'sweep':<8} {'disturbance':>12}  {'policy':<22} {'survival':>8} {'median':>7} "
            f"{'speed err':>9} {'E drift':>8}  first faults")
    units = f"{'':<8} {'':>12}  {'':<22} {'':>8} {'strides':>7} {'m/s RMS':>9} {'J RMS':>8}"
    out = [head, units, "-" * len(head)]
    last = None
    for r in rows:
        if last is not None and (r.sweep, disturbance(r)) != last:
            out.append("")
        last = (r.sweep, disturbance(r))
        faults = ", ".join(f"{k} {v}" for k, v in sorted(r.faults.items(), key=lambda kv: -kv[1])) or "-"
        err = f"{r.speed_error:9.3f}" if math.isfinite(r.speed_error) else f"{'-':>9}"
        out.append(f"{r.sweep:<8} {_disturbance_text(r):>12}  {_variant(r):<22} {100 * r.survival:7.1f}% "
                   f"{r.median_strides:7.0f} {err} {r.energy_drift:8.3f}  {faults}")
    return "\n".join(out)


def settings_dict(settings: StudySettings) -> dict:
    s = settings
    return {"robot": s.robot.to_dict(), "relative_stiffness": s.robot.R, "start_speed": s.speed,
            "start_height": s.height, "runs": s.runs, "strides": s.strides,
            "amplitudes": list(s.amplitudes), "pushes": list(s.pushes), "noise": list(s.noise),
            "terrain": s.terrain, "block_length": s.block_length, "seed": s.seed, "raibert_gain": s.raibert_gain,
            "raibert_gain_deg_per_mps": math.degrees(s.raibert_gain) / s.robot.velocity_scale,
            "retraction_rate": s.retraction_rate,
            "retraction_apex_deg": None if s.retraction_apex is None else math.degrees(s.retraction_apex),
            "retraction_gain": s.retraction_gain,
            "retraction_rate_deg_per_s": math.degrees(s.retraction_rate) / math.sqrt(s.robot.leg_length / s.robot.gravity),
            "push_rate": PUSH_RATE,
            "noise_unit": {"speed_mps": NOISE_UNIT[0], "height_m": NOISE_UNIT[1],
                           "angle_deg": math.degrees(NOISE_UNIT[2])},
            "foot_margin": FOOT_MARGIN, "lookahead": LOOKAHEAD,
            "units": "amplitude and block_length in l0, push in m/s, noise in levels of noise_unit, "
                     "speed_error m/s RMS, energy_drift J RMS"}


def write_csv(rows: list[Row], path: Path) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            d = asdict(r)
            d["faults"] = ";".join(f"{k}={v}" for k, v in sorted(r.faults.items()))
            w.writerow([d[c] for c in CSV_COLUMNS])
    return path


def study_json(settings: StudySettings, rows: list[Row], seconds: float | None = None) -> dict:
    out = {"settings": settings_dict(settings), "results": [r.json_row() for r in rows]}
    if seconds is not None:
        out["seconds"] = round(seconds, 2)
    return out


_COLOURS = {"fixed": "tab:gray", "mirror": "tab:purple", "raibert": "tab:orange", "table": "tab:blue",
            "table_thrust": "tab:red", "retraction": "tab:green"}


def plot_survival(settings: StudySettings, rows: list[Row], path: Path, dpi: int = 110) -> Path:
    """Survival (top) and median strides to the first fault (bottom) against each
    disturbance's size, one curve per policy and terrain knowledge."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    sweeps = [sw for sw in ("terrain", "push", "noise") if any(r.sweep == sw for r in rows)]
    fig = Figure(figsize=(max(4.6 * len(sweeps) + 1.2, 8.0), 7.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(sweeps), squeeze=False, sharex="col")
    r0 = settings.robot
    unit = NOISE_UNIT
    xlabels = {"terrain": f"random-{'block' if settings.terrain == 'blocks' else 'level'} amplitude "
                          "(% of leg length $l_0$)",
               "push": "push size (m/s, 1 in 10 strides, random direction)",
               "noise": f"noise level (x {unit[0]:g} m/s, {1000 * unit[1]:g} mm, {math.degrees(unit[2]):g} deg s.d.)"}
    for c, sw in enumerate(sweeps):
        top, bottom = axes[0, c], axes[1, c]
        sel = [r for r in rows if r.sweep == sw]
        zero = [r for r in rows if r.sweep == "terrain" and r.amplitude == 0.0] if sw != "terrain" else []
        for p, kn in settings.variants:
            if sw != "terrain" and p in ("table", "table_thrust") and not kn:
                continue                       # flat ground: known and blind are the same runs
            pts = [r for r in sel if r.policy == p and r.terrain_known == kn]
            pts += [r for r in zero if r.policy == p and r.terrain_known == kn]
            if not pts:
                continue
            pts.sort(key=disturbance)
            xs = np.array([disturbance(r) for r in pts]) * (100.0 if sw == "terrain" else 1.0)
            label = p if p not in ("table", "table_thrust") else (
                f"{p}, terrain {'known' if kn else 'blind'}" if sw == "terrain" else p)
            style = dict(color=_COLOURS[p], ls="-" if (kn or p not in ("table", "table_thrust")) else "--",
                         marker="o" if kn else "s", ms=4, lw=2.2 if p == "table_thrust" and kn else 1.4)
            top.plot(xs, [100 * r.survival for r in pts], label=label, **style)
            bottom.plot(xs, [max(r.median_strides, 0.8) for r in pts], **style)
        top.set_ylim(-3, 103)
        top.set_ylabel(f"runs without a fault in {settings.strides} strides (%)")
        bottom.set_yscale("log")
        bottom.set_ylim(0.8, settings.strides * 1.6)
        bottom.set_ylabel("median strides to the first fault")
        bottom.set_xlabel(xlabels[sw])
        where = (f" (blocks {settings.block_length:g} $l_0$ long)" if settings.terrain == "blocks"
                 else " (a new level every stride, no step faces)")
        top.set_title(_SWEEP_TITLE[sw] + (where if sw == "terrain" else " (flat ground)"))
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
        if sw == "terrain":
            l0 = r0.leg_length
            for ax in (top, bottom):
                ax.axvline(10, color="tab:red", lw=0.8, ls=":")
                ax.axvline(30, color="k", lw=0.8, ls=":")
            from matplotlib.lines import Line2D
            handles, labels = top.get_legend_handles_labels()
            handles += [Line2D([], [], color="tab:red", lw=0.8, ls=":"), Line2D([], [], color="k", lw=0.8, ls=":")]
            labels += ["goal: table_thrust (known) >= 99 % at +-10 % $l_0$",
                       f"Wu & Geyer 2013 (blind): ground changes\nup to 30 % $l_0$ ({0.3 * l0 * 100:.2g} cm here)"]
            top.legend(handles, labels, fontsize=7.5, loc="center left", bbox_to_anchor=(0.0, 0.55), framealpha=0.9)
        else:
            top.legend(fontsize=7.5, loc="lower left", framealpha=0.9)
    sep = "; " if len(sweeps) > 1 else "\n"
    fig.suptitle(f"Robustness on the batch stride map: {settings.runs} runs x {settings.strides} strides per point "
                 f"from ({settings.speed:g} m/s, {settings.height:g} m){sep}R = {r0.R:.1f}, CoF {r0.cof:g}, "
                 f"|thrust| <= {r0.max_thrust:g} $l_0$, seed {settings.seed}", fontsize=10)
    fig.savefig(path, dpi=dpi)
    return path


def write_outputs(settings: StudySettings, rows: list[Row], out_dir, seconds: float | None = None) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [plot_survival(settings, rows, out / "robustness.png"), write_csv(rows, out / "robustness.csv")]
    with open(out / "robustness.json", "w") as fh:
        json.dump(study_json(settings, rows, seconds), fh, indent=2, allow_nan=False)
        fh.write("\n")
    paths.append(out / "robustness.json")
    return paths
