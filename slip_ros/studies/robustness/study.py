"""The robustness study's runner: every run of every configuration as a lane of one
vectorised simulation on the batch stride map (``model.batch.stride_batch``), one
stride index of all lanes per call.

Every run starts at the same apex (v_ref, y_ref: default 1.0 m/s, 0.35 m), but the
deadbeat policy's at its own nominal apex (the gait it is designed for), and takes up to
S strides; it ends at its first fault: a stride outcome other than OK (a stumble,
including the foot meeting a step's face, a slip, a fall, ...), or a policy's fault (an
apex outside the lookup table's grid, no angle).  Per stride and lane: the apex as the
policy is given it (noise), the policy's choice (planning.policies, built by name from
the registry), the noise on the angle, a push (model.push: the stride restarts from the
new arc's apex with the angle already chosen), the touchdown on the run's ground
(model.terrain), the stride.  Every random number is drawn from (seed, run, stride):
the results do not depend on how the configurations are dealt over processes.

Disturbances, swept one at a time: random blocks of length L (per run, model.terrain
BlockTerrains; ``levels``: a new flat level per stride instead, no faces); pushes with
probability PUSH_RATE per stride in a random sagittal direction; Gaussian noise of a
level times NOISE_UNIT.  Terrain knowledge (table policies only): known, the policy is
given the terrain; blind, the ground of its last stance.

Units: non-dimensional inside (lengths l0, speeds sqrt(g l0), energy m g l0, angles rad
from the vertical); SI in :class:`Row`.  Model limits: the terrain is checked only for
the descending foot; the stance runs on the level piece the foot landed on.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ...model.batch import stride_batch
from ...model.flight import CONTACT, FACE
from ...model.outcome import Outcome
from ...model.push import push_arc
from ...model.terrain import BlockTerrains, touchdown_blocks
from ...planning.foothold import ANGLE_LIMIT
from ...planning.policies import (
    HEIGHT_POLICIES,
    POLICIES,
    Apexes,
    Reference,
    TablePolicies,
    batch_policy,
    reference_angle,
    schedule_touchdown,
)
from ...planning.table import LookupTable
from .settings import (
    FAULT_LABELS,
    FAULT_STEP_FACE,
    LEVELS_AHEAD,
    NOISE_UNIT,
    PUSH_RATE,
    TERRAINS,
    Row,
    StudySettings,
)

__all__ = ["Study", "run_study"]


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
            raise ValueError(
                f"the start apex ({s.speed:g} m/s, {s.height:g} m) has no 1st-order fixed point"
            ) from None
        self.tables = TablePolicies(table, self.v_ref, r.max_thrust)
        reference = Reference(
            angle=self.gamma0,
            speed=self.v_ref,
            height=self.y_ref,
            raibert_gain=s.raibert_gain,
            retraction_rate=s.retraction_rate,
            retraction_apex=s.retraction_apex,
            retraction_gain=s.retraction_gain,
            tables=self.tables,
            deadbeat_speed=s.deadbeat_speed,
            deadbeat_height=s.deadbeat_height,
            R=self.R,
            cof=self.cof,
            max_thrust=r.max_thrust,
        )
        self.configs = s.configs() if configs is None else configs
        used = {c[1] for c in self.configs} | {"retraction"}
        self.policies = {name: batch_policy(name, reference) for name in POLICIES if name in used}
        self.retraction = self.policies["retraction"]
        self.deadbeat = self.policies.get("deadbeat")
        # retraction: by default the apex angle whose flat-ground touchdown from the start is gamma0
        self.omega, self.gamma_apex = self.retraction.omega, self.retraction.gamma_apex
        if not self.tables.inside(self.v_ref, self.y_ref):
            raise ValueError(
                f"the start apex ({s.speed:g} m/s, {s.height:g} m) is outside the "
                "lookup table's grid"
            )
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
        DB, RT = (POLICIES.index(name) for name in ("deadbeat", "retraction"))
        # each lane's start apex and reference speed: deadbeat's at its nominal apex
        v0, y0 = np.full(lanes, self.v_ref), np.full(lanes, self.y_ref)
        if self.deadbeat is not None:
            v0[pol == DB], y0[pol == DB] = self.deadbeat.speed, self.deadbeat.height
        # lane state (world datum z = 0, x from the start apex)
        st = dict(
            lane=np.arange(lanes),
            x=np.zeros(lanes),
            Y=y0.copy(),
            v=v0.copy(),
            G=np.zeros(lanes),
            glo=np.full(lanes, -self.gamma0),
        )
        E0 = y0 + 0.5 * v0**2
        done = np.zeros(lanes, dtype=np.int64)  # strides completed
        fault = np.full(lanes, -1, dtype=np.int64)
        sq = np.zeros(lanes)  # sum of squared speed errors over apexes
        energy = np.full(lanes, E0)  # apex energy at the last apex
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
            gamma, u, pfault = self._policies(
                lane, pol[lane], known[lane], amp[lane], rl, st, ov, oY
            )
            chosen = gamma
            gamma = np.clip(gamma + nz[:, 2], -ANGLE_LIMIT, ANGLE_LIMIT)
            # a push after the apex: the stride from the new arc's apex (ta after the push)
            v, Y, x = st["v"], st["Y"], st["x"]
            pushed = (push[lane] > 0) & (w[rl, 0] < PUSH_RATE)
            ta = np.zeros(lane.size)
            if pushed.any():
                th = 2.0 * math.pi * w[rl, 1]
                dvx, dvz = push[lane] * np.cos(th), push[lane] * np.sin(th)
                xa, ya, va, tp = push_arc(x, Y, v, 0.0, dvx, dvz)
                v, Y, x = (np.where(pushed, a, b) for a, b in ((va, v), (ya, Y), (xa, x)))
                ta = np.where(pushed, tp, 0.0)
            retr = pol[lane] == RT
            dead = (pol[lane] == DB) & (pfault < 0)
            flight = retr | (pol[lane] == DB)
            on_terrain = (amp[lane] > 0) & ~flight
            G = np.zeros(lane.size)
            if on_terrain.any() and self.levels:  # a level per stride: the flat stride on it
                t = np.flatnonzero(on_terrain)
                G[t] = self.terrains.level(rl[t], amp[lane][t], np.full(t.size, k))
                G[t[Y[t] - G[t] <= np.cos(gamma[t])]] = np.nan  # too low for the leg: a stumble
            elif on_terrain.any():
                t = np.flatnonzero(on_terrain)
                self.terrains.ensure(float(np.max(x[t])) + 20.0)
                G[t], _ = touchdown_blocks(
                    self.terrains, rl[t], amp[lane][t], x[t], Y[t], v[t], gamma[t]
                )
            r_out = None
            if retr.any():  # the retracting leg's first contact
                t = np.flatnonzero(retr)
                gamma[t], G[t], r_out = self._retraction(
                    rl[t], amp[lane][t], x[t], Y[t], v[t], gamma[t], k
                )
            d_out = None
            if dead.any():  # the scheduled leg's first contact, on the clock of its apex
                t = np.flatnonzero(dead)
                gamma[t], u[t], G[t], d_out = self._deadbeat(
                    rl[t], amp[lane][t], x[t], Y[t], v[t], ov[t], gamma[t] - chosen[t], ta[t], k
                )
            stumble = ~np.isfinite(G) & (pfault < 0)
            ok_in = (pfault < 0) & ~stumble & (Y - G > 0)
            code = np.where(pfault >= 0, pfault, np.where(stumble, int(Outcome.STUMBLE), -1))
            # above the ground under the foot at the apex: a step's face
            if stumble.any() and not self.levels:
                t = np.flatnonzero(stumble)
                under = self.terrains.height(rl[t], amp[lane][t], x[t] + np.sin(gamma[t]))
                code[t[(Y[t] - np.cos(gamma[t]) > under) & ~flight[t]]] = FAULT_STEP_FACE
            if r_out is not None:
                t = np.flatnonzero(retr)
                code[t[r_out == FACE]] = FAULT_STEP_FACE
            if d_out is not None:
                t = np.flatnonzero(dead)
                code[t[d_out == FACE]] = FAULT_STEP_FACE
            nxt = {}
            idx = np.flatnonzero(ok_in)
            if idx.size:
                b = stride_batch(
                    v[idx], Y[idx], gamma[idx], self.R, self.cof, u[idx], ground=G[idx]
                )
                code[idx] = np.where(b.outcome == Outcome.OK, -1, b.outcome)
                nxt = dict(
                    v=b.apex_speed, Y=b.apex_height, x=x[idx] + b.apex_x, glo=b.liftoff_angle
                )
            code[~ok_in & (code < 0)] = int(Outcome.STUMBLE)
            alive = code < 0
            if trace is not None:
                full = {key: np.full(lane.size, np.nan) for key in ("v", "Y", "x")}
                for key in full:
                    if idx.size:
                        full[key][idx] = nxt[key]
                trace(
                    dict(
                        stride=k,
                        lane=lane,
                        run=rl,
                        x=x,
                        Y=Y,
                        v=v,
                        gamma=gamma,
                        thrust=u,
                        ground=G,
                        code=code,
                        pushed=pushed,
                        next_v=full["v"],
                        next_Y=full["Y"],
                        next_x=full["x"],
                    )
                )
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
            sq[lk] += (st["v"] - v0[lk]) ** 2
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
            if name in HEIGHT_POLICIES:  # blind, then known (flat ground: as blind)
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

    def _stride_ground(self, r, a, x, k):
        """(ground(i, fx): the height (l0) under a foot at fx of run i; the lowest ground
        each run can meet) for stride k of runs r at amplitudes a from apexes at x."""
        T = self.terrains
        if self.levels:
            lev = T.level(r, a, np.full(r.size, k))

            def ground(i, fx):
                return lev[i]

            return ground, lev
        T.ensure(float(np.max(x)) + 20.0)

        def ground(i, fx):
            return T.height(r[i], a[i], fx)

        return ground, -a

    def _retraction(self, r, a, x, Y, v, gamma_apex, k):
        """Touchdown angle, ground and outcome (retraction_touchdown's) of retracting legs
        from the apex (x, Y, v) with the apex angle gamma_apex, on this stride's ground."""
        ground, low = self._stride_ground(r, a, x, k)
        return self.retraction.touchdown(ground, low, x, Y, v, gamma_apex)

    def _deadbeat(self, r, a, x, Y, v, measured, offset, ta, k):
        """Touchdown angle, thrust, ground (NaN: none) and first_contact's outcome of the
        scheduled legs of apexes (x, Y, v) on this stride's ground: the schedule of the
        measured apex speed, the angle's noise an offset over it; after a push the arc's
        apex lies ta after the apex the schedule answers (and the push)."""
        ground, low = self._stride_ground(r, a, x, k)
        td = schedule_touchdown(
            self.deadbeat.schedule(measured), ground, low, x, Y, v, offset, ta, np.maximum(-ta, 0)
        )
        G = np.where(td.outcome == CONTACT, td.ground, np.nan)
        return td.angle, td.thrust, G, td.outcome

    def _rows(self, cfg, done, fault, sq, energy, E0) -> list[Row]:
        """One Row per configuration (E0: each lane's start energy)."""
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
            rows.append(
                Row(
                    sweep=sweep,
                    policy=p,
                    terrain_known=bool(kn),
                    amplitude=a,
                    push=pu,
                    noise=nz,
                    runs=s.runs,
                    strides=s.strides,
                    survival=float(np.mean(f < 0)),
                    median_strides=float(np.median(d)),
                    speed_error=(
                        float(math.sqrt(sq[sel].sum() / total) * self.vs) if total else math.nan
                    ),
                    energy_drift=float(math.sqrt(np.mean((energy[sel] - E0[sel]) ** 2)) * ej),
                    faults=faults,
                    strides_done=int(d.sum() + np.count_nonzero(f >= 0)),
                )
            )
        return rows


def run_study(settings: StudySettings, table: LookupTable, progress=None) -> list[Row]:
    return Study(settings, table).run(progress)
