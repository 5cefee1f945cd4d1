"""Reproduce's and the study's "closed loop": does shaping still matter under the arm's own feedback?

The paper's claim is about an open-loop controller. Real arms run joint feedback on top of the plan's
torque (docs/design.md §8 "Closed loop"). This section judges the plans of the study under joint PD
tracking of each plan, Kp = s Kp_stiff and Kd = s Kd_stiff (the arm's stated stiff set,
:func:`~dynshape.control.stiff_gains`; the reference arm's (1000, 300, 30) N m/rad and (50, 15, 1.5)
N m s/rad), at the gain scales :data:`GAIN_SCALES`, no delay and exact measurements, the feedback acting
up to the nominal hit (the coast after it is not tracked). Every cell is simulated (the same draws for
every plan and scale of a reading) and predicted (:func:`~dynshape.analysis.predict_hit` with the
controller), under the configured noise and the hard reading (sigma^2 = 16 held 1 ms).

Derived per reading: the lowest gain scale at which each plan's simulated success reaches
:data:`TARGET` (on the grid, and by :func:`~dynshape.planning.gain_search.lowest_gain_scale` on the
prediction), and the gain scale at which shaping's advantage (the paper plan's success minus the
baseline's) falls below :data:`ADVANTAGE_PP` percentage points (on the grid, interpolated linearly in
log s between the grid scales that bracket it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dynshape.analysis import predict_hit
from dynshape.analysis.bat import BatBall
from dynshape.control import Controller, stiff_gains
from dynshape.experiments.experiment import ensemble_outcome
from dynshape.experiments.parallel import Pending
from dynshape.model import Arm
from dynshape.noise import NoiseModel
from dynshape.planning import HittingPlan
from dynshape.planning.gain_search import GainSearch, lowest_gain_scale
from dynshape.simulation import monte_carlo
from dynshape.task import DEFAULT_DIRECTION_TOLERANCE

__all__ = ["ADVANTAGE_PP", "GAIN_SCALES", "TARGET", "GainCell", "GainJob", "GainReading", "GainSection",
           "advantage_scale", "gain_job", "gain_section", "grid_scale"]

#: The gain scales judged (x the stiff set).
GAIN_SCALES = (0.0, 0.001, 0.01, 0.1, 1.0)
#: The success a plan must reach for its "gain scale at 99 %".
TARGET = 0.99
#: Shaping's advantage [percentage points] below which feedback has made it moot.
ADVANTAGE_PP = 2.0


@dataclass(frozen=True)
class GainCell:
    """One plan at one gain scale under one reading: simulated and predicted contact and success."""

    plan: str
    reading: str
    scale: float
    simulated: dict[str, float]
    predicted: dict[str, object]

    def summary(self) -> dict[str, object]:
        """JSON-ready."""
        return {"plan": self.plan, "reading": self.reading, "gain_scale": self.scale,
                "simulated": self.simulated, "predicted": self.predicted}


@dataclass(frozen=True)
class GainReading:
    """What one reading gives: per plan the lowest grid scale reaching :data:`TARGET` (simulated; ``None``:
    none on the grid) and the prediction's search; the scale where shaping's advantage falls below
    :data:`ADVANTAGE_PP` (``None``: not on the grid)."""

    label: str
    noise: NoiseModel
    at_target: dict[str, float | None]
    searched: dict[str, GainSearch]
    advantage_below: float | None

    def summary(self) -> dict[str, object]:
        """JSON-ready."""
        return {"label": self.label, "noise": self.noise.describe(),
                "gain_scale_at_99_simulated": self.at_target,
                "gain_scale_at_99_predicted": {k: v.summary() for k, v in self.searched.items()},
                "gain_scale_advantage_below_2pp": self.advantage_below}


@dataclass(frozen=True)
class GainSection:
    """Every cell, the readings' derived scales, the stiff gain set and the trials per cell."""

    cells: tuple[GainCell, ...]
    readings: tuple[GainReading, ...]
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    trials: int
    scales: tuple[float, ...] = GAIN_SCALES
    plans: tuple[str, ...] = field(default=())

    def cell(self, plan: str, reading: str, scale: float) -> GainCell:
        """The cell of ``plan`` at ``scale`` under ``reading``."""
        return next(c for c in self.cells if c.plan == plan and c.reading == reading and c.scale == scale)

    def summary(self) -> dict[str, object]:
        """JSON-ready (``summary.json``'s ``gains``)."""
        return {"controller": "pd", "kp": list(self.kp), "kd": list(self.kd),
                "gain_scales": list(self.scales), "trials": self.trials, "plans": list(self.plans),
                "target_success": TARGET,
                "advantage_pp": ADVANTAGE_PP, "readings": [r.summary() for r in self.readings],
                "cells": [c.summary() for c in self.cells]}


def grid_scale(scales: tuple[float, ...], success: list[float], target: float = TARGET) -> float | None:
    """The lowest scale of the grid whose success reaches ``target`` (``None``: none does)."""
    return next((s for s, v in zip(scales, success) if v >= target), None)


def advantage_scale(scales: tuple[float, ...], advantage_pp: list[float],
                    below: float = ADVANTAGE_PP) -> float | None:
    """The scale at which the advantage first falls below ``below``: a grid scale when it is already
    below at the grid's first, else interpolated linearly in log10(s) between the bracketing scales
    (a zero scale counts as two decades under the next); ``None`` when it never does on the grid."""
    for i, value in enumerate(advantage_pp):
        if value < below:
            if i == 0:
                return scales[0]
            s0, s1 = scales[i - 1], scales[i]
            x0 = np.log10(s0) if s0 > 0 else np.log10(s1) - 2.0
            x1 = np.log10(s1)
            a0, a1 = advantage_pp[i - 1], value
            x = x0 + (a0 - below) / (a0 - a1) * (x1 - x0)
            return float(10.0 ** x)
    return None


#: One (reading, plan) of the section: (arm, reading label, plan name, plan, bat, noise, trials, seed,
#: engine, gain scales, direction tolerance).
GainJob = tuple[Arm, str, str, HittingPlan, BatBall, NoiseModel, int, int, str, tuple[float, ...], float]


def gain_job(job: GainJob) -> tuple[list[GainCell], list[float], GainSearch]:
    """One plan under one reading at every gain scale (a worker's entry point): its cells, their simulated
    successes and the prediction's lowest gain scale reaching :data:`TARGET`."""
    arm, label, name, plan, bat, noise, trials, seed, engine, scales, tol = job
    kp, kd = stiff_gains(arm)
    stiff = Controller.pd(kp, kd)
    nominal = plan.coasting()
    cells: list[GainCell] = []
    success: list[float] = []
    for scale in scales:
        ctrl = stiff.with_gain_scale(scale)
        ens = monte_carlo(arm, nominal, noise, trials=trials, seed=seed, engine=engine, progress=False,
                          controller=ctrl)
        out = ensemble_outcome(arm, bat, ens)
        hit = float(out.success(tol).mean())
        pred = predict_hit(arm, plan, bat, noise, direction_tolerance=tol, controller=ctrl)
        cells.append(GainCell(
            plan=name, reading=label, scale=scale,
            simulated={"trials": out.trials, "contact": out.hit_rate, "success": hit},
            predicted={"p_contact": float(pred.contact_probability),
                       "p_success": float(pred.success_probability), "valid": bool(pred.valid),
                       "flags": list(pred.flags)}))
        success.append(hit)
    searched = lowest_gain_scale(arm, plan, bat, noise, stiff, target=TARGET, direction_tolerance=tol)
    return cells, success, searched


def gain_section(arm: Arm, plans: dict[str, dict[str, HittingPlan]],
                 geometries: dict[str, dict[str, BatBall]], readings: dict[str, NoiseModel], *,
                 trials: int, seed: int, engine: str = "numba", scales: tuple[float, ...] = GAIN_SCALES,
                 direction_tolerance: float = DEFAULT_DIRECTION_TOLERANCE,
                 made: dict[tuple[str, str], Pending] | None = None) -> GainSection:
    """The section (module docs): ``plans`` and ``geometries`` are reading label -> plan name -> the plan
    and its bat and ball (a plan made for each reading, as the robust plan, differs by reading), every
    reading with the same plan names; ``trials`` Monte Carlo trials per cell seeded by ``seed``; success
    within ``direction_tolerance`` [rad] of the hitting direction.

    ``made``: (reading, plan name) -> that pair's :func:`gain_job` already given to a pool (with these
    arguments); the others are judged here."""
    kp, kd = stiff_gains(arm)
    cells: list[GainCell] = []
    derived: list[GainReading] = []
    names = tuple(next(iter(plans.values())))
    made = {} if made is None else made
    for label, noise in readings.items():
        success: dict[str, list[float]] = {}
        searched: dict[str, GainSearch] = {}
        for name in names:
            if (label, name) in made:
                pair_cells, success[name], searched[name] = made[(label, name)].result()[0]
            else:
                pair_cells, success[name], searched[name] = gain_job(
                    (arm, label, name, plans[label][name], geometries[label][name], noise, trials, seed,
                     engine, tuple(scales), direction_tolerance))
            cells += pair_cells
        at = {name: grid_scale(scales, success[name]) for name in names}
        below = None
        if "shaped" in success and "baseline" in success:
            adv = [100.0 * (a - b) for a, b in zip(success["shaped"], success["baseline"])]
            below = advantage_scale(scales, adv)
        derived.append(GainReading(label=label, noise=noise, at_target=at, searched=searched,
                                   advantage_below=below))
    return GainSection(cells=tuple(cells), readings=tuple(derived), kp=tuple(kp.tolist()),
                       kd=tuple(kd.tolist()), trials=trials, scales=tuple(scales), plans=names)
