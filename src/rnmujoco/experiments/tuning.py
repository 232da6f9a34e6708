"""Fair tuning: one optimiser, one stated cost, the same budget for every controller, and the
margins as a constraint.

Optimiser (``optimizer``, :mod:`rnmujoco.experiments.optimisers`): CMA-ES (pycma, the
default) or differential evolution (scipy) over each controller's search space
(:mod:`rnmujoco.experiments.search_space`: its parameters and mode switches), from the start
(``start``: the parameters as given, "current", or the physics-based values, "physics"),
seeded, exactly ``budget`` evaluations per restart and part, no early stop; a restart's
result is kept only if it beats the start (so tuning is never worse on its training cost).

Training set (``case``, :mod:`rnmujoco.experiments.training`): its parts, each tuned in turn
with the whole budget (``comparison``: the arm's, then the bench's). The cost of a candidate
over a part's runs (:func:`aggregate_cost`): the mean of its runs' costs (default) or the
worst; a run's cost is the sum of the terms of :mod:`rnmujoco.experiments.cost`.

The margins as a constraint (the pre-check): before any run, the candidate's loops at the
plant's linear points (:mod:`rnmujoco.analysis.linear_loops`: the arm's 9 held points, the
bench's 6; on every plant variant of the part whose linear model differs, dry friction off)
must keep Ms <= 2 at every cylinder and point, be stable, and on the arm keep the closed
loop's first hydraulic mode's damping zeta >= ``min_zeta`` (0.05). With ``moving_margins``
(off by default) the arm's loops must also keep Ms <= 2 at its 9 moving points (a quarter and
half way out, half way back on the arc with 0 / 500 / 1000 kg, frozen in time at the plan's
speed: ``linearize(..., moving=True)``, the seals sliding with the friction of the variant's
arc runs). There only Ms is required: the clamp head's swing on its sliding pin is undamped in
that model (its bearing friction a constant torque while it slides), and a loop that grows it
at 0.01 1/s (a 100 s time constant against a 20 s arc) is not what the constraint is about.
It is off by default because that undamped swing, not a sourced property of the machine, then
decides the ADRC pair's design (docs/tuning.md). A candidate that does not pass
is rejected without its runs: its cost is REJECTED (1 + v), v the summed violation (Ms / 2 - 1,
1 - zeta / 0.05 where below, 1 if unstable), which tells the optimiser which way is
feasible. Without the pre-check (``precheck=False``, the reference) every candidate is run
and then judged the same way, so the costs, and the result, are the same.

The margins in the cost: a candidate that passes pays W_MARGIN (Ms - 1.5)^2 per plant variant
whose largest Ms (over its points and cylinders) is above 1.5, 40 x (Ms - 1.5)^2: 10 at Ms 2,
2.5 at 1.75, 0 below 1.5 (about the arm's J of one arc run at Ms 2). Without it the cost's
optimum sits on the constraint (tracking improves with loop gain until Ms = 2 on the soft
plant), where a search converges slowly from inside and a machine's loop would keep no
margin beyond the stated one; with it the optimum is interior and the cost prices robustness.

Pruning (``prune_factor``, CMA-ES only): a part's runs go in two stages, the first third of
them (the comparison's arm: its four hold runs, where a ringing loop shows), then the rest;
after the first stage a candidate whose cost so far (a lower bound of its final cost: the
runs done over the part's count for the mean) exceeds ``prune_factor`` x the best complete
cost of its restart so far is stopped. A stopped candidate that could still be among the
generation's best mu (the ones CMA-ES's update uses, in order) is completed, so the search
takes the same path as without pruning; its reported cost is the lower bound. DE's selection
compares each trial with its own target, whose cost the map does not see: DE runs unpruned.

Parallel evaluation: every (candidate, training run) pair and every pre-check is one task
(:mod:`rnmujoco.experiments.task_pool`: this process, local processes or a Dask cluster), a
generation's tasks of one stage at once; the reductions are in the set's order, so where the
tasks ran does not change the result; restarts run side by side on the same workers.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from rnmujoco.control.controllers import CONTROLLERS
from rnmujoco.control.controllers.plugins import resolve_controller
from rnmujoco.errors import DivergenceError, ParameterError, UserError
from rnmujoco.experiments import cost as C
from rnmujoco.experiments import search_space as S
from rnmujoco.experiments.cost import DIVERGED, TERMS
from rnmujoco.experiments.optimisers import OPTIMISERS, run_cma, run_de
from rnmujoco.experiments.task_pool import make_pool
from rnmujoco.experiments.training import (
    ARC_LOADS_KG,
    TRAINING_CASES,
    TrainingPart,
    TrainingRun,
    run_scenarios,
    training_parts,
    training_plants,
    training_runs,
    variant_params,
)
from rnmujoco.params import Params
from rnmujoco.simulation.runner import run_scenario

__all__ = ["cost", "evaluate", "tune", "TuneResult", "PartResult", "Evaluation",
           "params_to_toml", "with_values", "aggregate_cost", "TRAINING_CASES",
           "ARC_LOADS_KG", "training_plants", "AGGREGATES", "STARTS", "OPTIMISERS",
           "REJECTED", "PRUNE_FACTOR", "DEFAULT_OPTIMIZER", "search_space"]

search_space = S.search_space
AGGREGATES = ("mean", "worst")
STARTS = ("current", "physics")
DEFAULT_OPTIMIZER = "cma"
#: a rejected candidate's cost, times (1 + its violation): above any run's, below DIVERGED
#: for a violation under 9
REJECTED = 1e5
#: a candidate's runs stop once its cost so far exceeds this times its restart's best
PRUNE_FACTOR = 2.0
#: the closed loop's first-mode damping the arm's loops must keep (analysis.linear_loops)
MIN_ZETA = 0.05


def aggregate_cost(run_costs, aggregate: str = "mean") -> float:
    """The cost over a part from its runs' costs, in the set's order: their mean or the worst
    of them; DIVERGED if any run diverged."""
    if any(not math.isfinite(c) or c >= DIVERGED for c in run_costs):
        return DIVERGED
    if aggregate == "mean":
        return sum(run_costs) / len(run_costs)
    if aggregate == "worst":
        return max(run_costs)
    raise UserError(f"--aggregate {aggregate!r} is not allowed; allowed: {', '.join(AGGREGATES)}")


def _lower_bound(partial: list[float], n_runs: int, aggregate: str) -> float:
    """What the runs done say of the final cost at least (costs are >= 0)."""
    if any(c >= DIVERGED for c in partial):
        return DIVERGED
    return sum(partial) / n_runs if aggregate == "mean" else max(partial)


def with_values(params: Params, controller: str, plants, values: dict) -> Params:
    """``params`` with ``values`` in the sections of ``plants`` (a training case's name, or
    plants: ``[controllers.X]`` for the arm, ``[controllers.X.bench]`` for the bench); a
    plug-in's values go to its ``[plugins.<name>]`` table."""
    if controller not in CONTROLLERS:
        return params.with_plugin(resolve_controller(controller).label, **values)
    if isinstance(plants, str):
        plants = training_plants(plants)
    for plant in plants:
        section = f"controllers.{controller}" + (".bench" if plant == "bench" else "")
        params = params.replace(section, **values)
    return params


# ---------------------------------------------------------------- the tasks
@dataclass(frozen=True)
class _TuneContext:
    """What every task of one job shares (sent to each worker once)."""

    params: Params
    controller: object
    seed: int
    parts: tuple[TrainingPart, ...]
    min_zeta: float = MIN_ZETA
    moving_margins: bool = False


def _run_task(ctx: _TuneContext, part: int, values: dict | None, r: int):
    """One training run of part ``part`` with ``values`` (None: the parameters as given,
    whose errors are the user's and raised): (its cost, its terms or None if it diverged)."""
    pt = ctx.parts[part]
    run = pt.runs[r]
    try:
        p = ctx.params if values is None else with_values(ctx.params, ctx.controller,
                                                         pt.plants, values)
        p = variant_params(p, run.variant)
        total, terms = 0.0, dict.fromkeys(TERMS, 0.0)
        for sc in run_scenarios(run, p, ctx.seed).values():
            try:
                rec = run_scenario(sc, ctx.controller, p, record_terms=False)
            except DivergenceError:
                return DIVERGED, None
            t = C.run_terms(rec, sc, p)
            if t is None:
                return DIVERGED, None
            for k, v in t.items():
                terms[k] += v
            total += sum(t.values())
        return total, terms
    except ParameterError:  # e.g. an ESO bandwidth too high for the control period
        if values is None:
            raise
        return DIVERGED, None


@dataclass(frozen=True)
class Check:
    """One plant variant's linear verdict: the largest Ms, the smallest closed-loop first-mode
    damping (None: not required, or a plug-in's), the fastest growth (None: a plug-in's)."""

    plant: str
    variant: str
    ms: float
    zeta: float | None
    growth_1_s: float | None
    zeta_required: bool

    @property
    def violation(self) -> float:
        from rnmujoco.analysis.linear_loops import GROWTH_LIMIT_1_S, MS_LIMIT
        v = max(0.0, self.ms / MS_LIMIT - 1.0) if math.isfinite(self.ms) else 10.0
        if self.growth_1_s is not None and not self.growth_1_s < GROWTH_LIMIT_1_S:
            v += 1.0
        if self.zeta_required and self.zeta is not None and self.zeta < MIN_ZETA:
            v += 1.0 - self.zeta / MIN_ZETA
        return v


def _check_task(ctx: _TuneContext, part: int, values: dict | None, variant: str,
                plant: str) -> Check:
    """The linear pre-check of ``values`` on one plant variant."""
    from rnmujoco.analysis.linear_loops import MOVING_POINTS, analyse
    pt = ctx.parts[part]
    p = ctx.params if values is None else with_values(ctx.params, ctx.controller, pt.plants,
                                                     values)
    p = variant_params(p, variant)
    moving = ctx.moving_margins and plant == "arm"
    try:
        res = analyse(ctx.controller, p, plant, identify_once=True)
        # moving: Ms only (see the module doc)
        res_moving = analyse(ctx.controller, p, plant, MOVING_POINTS, identify_once=True) \
            if moving else []
    except (ParameterError, np.linalg.LinAlgError):
        if values is None:
            raise
        return Check(plant, variant, math.inf, None, None, plant == "arm")
    ms = max(max(r.ms.values()) for r in [*res, *res_moving])
    zetas = [r.zeta_first for r in res if r.zeta_first is not None]
    growth = [r.growth_1_s for r in res if r.growth_1_s is not None]
    return Check(plant, variant, ms if math.isfinite(ms) else math.inf,
                 min(zetas) if zetas else None, max(growth) if growth else None,
                 plant == "arm" and ctx.min_zeta > 0)


#: the margin term: W_MARGIN (Ms - MARGIN_MS)^2 per plant variant where its largest Ms is
#: above MARGIN_MS (module doc)
W_MARGIN, MARGIN_MS = 40.0, 1.5


def margin_cost(checks) -> float:
    """The candidate's margin term from its pre-check (module doc)."""
    return sum(W_MARGIN * max(0.0, ch.ms - MARGIN_MS) ** 2 for ch in checks
               if math.isfinite(ch.ms))


def _task(ctx: _TuneContext, kind: str, part: int, values, arg, plant=None):
    if kind == "run":
        return _run_task(ctx, part, values, arg)
    return _check_task(ctx, part, values, arg, plant)


def _check_variants(params: Params, part: TrainingPart) -> list[tuple[str, str]]:
    """(plant, variant) pairs the pre-check judges a part on: each variant of the part's runs
    whose held linear model differs (the low-friction plants' are their base's: the held
    model has no dry friction). Of the variants that share one, a variant the part's moving
    runs (not the hold) use stands for them: the moving points' models keep its friction."""
    from rnmujoco.analysis.linear_loops import plant_key
    index, out = {}, []
    for r in part.runs:
        key = (r.plant, plant_key(variant_params(params, r.variant)))
        if key not in index:
            index[key] = len(out)
            out.append((r.plant, r.variant, r.case != "hold"))
        elif r.case != "hold" and not out[index[key]][2]:
            out[index[key]] = (r.plant, r.variant, True)
    return [(plant, variant) for plant, variant, _ in out]


# ---------------------------------------------------------------- a candidate's evaluation
@dataclass(eq=False)
class Candidate:
    """One evaluated candidate: its values, cost, the runs' costs and terms (None where not
    run), its pre-check and how it ended ("complete", "rejected", "pruned", "diverged")."""

    values: dict | None
    cost: float
    run_costs: list[float | None]
    run_terms: list[dict | None]
    checks: list[Check] = field(default_factory=list)
    status: str = "complete"
    #: the margin term (in ``cost``; :func:`margin_cost`)
    margin: float = 0.0


class _Stats:
    def __init__(self):
        self.lock = threading.Lock()
        self.candidates = self.runs = self.rejected = self.pruned = self.completed = 0

    def add(self, **kw):
        with self.lock:
            for k, v in kw.items():
                setattr(self, k, getattr(self, k) + v)

    def as_dict(self) -> dict[str, int]:
        return {k: getattr(self, k) for k in ("candidates", "runs", "rejected", "pruned",
                                               "completed")}


class _Evaluator:
    """A part's candidates through the pool: the pre-check, the runs in stages, the pruning
    (module doc). One per restart (its best so far is its own); ``progress(n)`` gets the
    candidates finished over every evaluator sharing ``counter``."""

    def __init__(self, pool, ctx: _TuneContext, part: int, space, aggregate: str,
                 precheck: bool, prune_factor: float, check_variants, counter, stats):
        self.pool, self.ctx, self.part, self.space = pool, ctx, part, space
        self.aggregate, self.precheck, self.prune_factor = aggregate, precheck, prune_factor
        self.check_variants = check_variants
        self.n_runs = len(ctx.parts[part].runs)
        first = -(-self.n_runs // 3)
        self.stages = [list(range(first)), list(range(first, self.n_runs))]
        self.stages = [s for s in self.stages if s]
        self.best = math.inf
        self.seen: dict[tuple, Candidate] = {}
        self.counter, self.stats = counter, stats

    def _checks(self, cands: list[Candidate]) -> None:
        tasks = [("check", self.part, c.values, v, plant) for c in cands
                 for plant, v in self.check_variants]
        out = self.pool.map(tasks) if tasks else []
        k = len(self.check_variants)
        for i, c in enumerate(cands):
            c.checks = out[i * k:(i + 1) * k]

    def _run(self, cands: list[Candidate], runs_of) -> None:
        tasks = [(c, r) for c in cands for r in runs_of(c)]
        out = self.pool.map([("run", self.part, c.values, r) for c, r in tasks])
        self.stats.add(runs=len(tasks))
        for (c, r), (total, terms) in zip(tasks, out):
            c.run_costs[r], c.run_terms[r] = total, terms

    def _violation(self, c: Candidate) -> float:
        return sum(ch.violation for ch in c.checks)

    def _finish(self, c: Candidate) -> None:
        """A candidate's cost from its runs and its margin term."""
        c.margin = margin_cost(c.checks)
        c.cost = aggregate_cost(c.run_costs, self.aggregate)
        c.status = "complete" if c.cost < DIVERGED else "diverged"
        if c.status == "complete":
            c.cost += c.margin

    def _candidate(self, v: dict | None) -> tuple[Candidate, bool]:
        """The candidate of values ``v`` (the one seen before, if any) and whether it is new
        to this generation's runs (not evaluated before)."""
        key = None if v is None else tuple(v.items())
        if key is not None and key in self.seen:
            c = self.seen[key]
            return c, c.status == "checked"       # a rejected or evaluated one: known
        c = Candidate(v, math.nan, [None] * self.n_runs, [None] * self.n_runs,
                      status="checked")
        if key is not None:
            self.seen[key] = c
        return c, True

    def feasible(self, values_list: list[dict]) -> list[bool]:
        """Whether each candidate passes the pre-check (checked once; CMA-ES resamples those
        that do not, :func:`rnmujoco.experiments.optimisers.run_cma`)."""
        cands = [self._candidate(v)[0] for v in values_list]
        self._checks([c for c in dict.fromkeys(cands) if not c.checks])
        out = [self._violation(c) == 0.0 for c in cands]
        bad = list(dict.fromkeys(c for c, o in zip(cands, out) if not o and c.status ==
                                 "checked"))
        if self.precheck:
            for c in bad:
                c.status = "rejected"
                c.cost = REJECTED * (1.0 + self._violation(c))
            self.stats.add(rejected=len(bad))
        else:        # the reference runs every sample it draws, then judges it
            self._evaluate_fresh(bad, None)
        return out

    def evaluate(self, values_list: list[dict | None], mu: int | None = None) -> list[Candidate]:
        """The candidates' costs (``mu``: CMA-ES's parents; None: no pruning)."""
        cands, fresh = [], []
        for v in values_list:
            c, new = self._candidate(v)
            cands.append(c)
            if new and c not in fresh:
                fresh.append(c)
        self._evaluate_fresh(fresh, mu, cands)
        self.counter(sum(c.values is not None for c in fresh))
        return cands

    def _evaluate_fresh(self, fresh: list[Candidate], mu: int | None,
                        cands: list[Candidate] | None = None) -> None:
        cands = fresh if cands is None else cands
        # the linear checks first (cheap); the reference (no pre-check) runs every candidate
        # anyway and judges it the same way afterwards
        self._checks([c for c in fresh if not c.checks])
        alive = [c for c in fresh if not self.precheck or self._violation(c) == 0.0]
        prune = mu is not None and self.prune_factor > 0
        # without pruning all runs at once: no stage waits for the slowest of the first
        for s, stage in enumerate(self.stages if prune else [list(range(self.n_runs))]):
            self._run(alive, lambda c, stage=stage: stage)
            if prune and s + 1 < len(self.stages) and math.isfinite(self.best):
                keep = []
                for c in alive:
                    lb = _lower_bound([x for x in c.run_costs if x is not None], self.n_runs,
                                      self.aggregate) + margin_cost(c.checks)
                    if lb > self.prune_factor * self.best and self._violation(c) == 0.0:
                        c.cost, c.status = lb, "pruned"
                    else:
                        keep.append(c)
                alive = keep
        for c in fresh:
            v = self._violation(c)
            if v > 0.0:
                c.cost, c.status = REJECTED * (1.0 + v), "rejected"
            elif c.status != "pruned":
                self._finish(c)
        # a stopped candidate that could be among the best mu is completed (module doc)
        pruned = list({id(c): c for c in cands if c.status == "pruned"}.values())
        while mu is not None and pruned:
            known = sorted(c.cost for c in cands if c.status != "pruned")
            low = min(pruned, key=lambda c: c.cost)
            if len(known) >= mu and known[mu - 1] <= low.cost:
                break
            self._run([low], lambda c: [r for r in range(self.n_runs)
                                        if c.run_costs[r] is None])
            self._finish(low)
            pruned.remove(low)
            self.stats.add(completed=1)
        self.stats.add(candidates=len(fresh),
                       rejected=sum(c.status == "rejected" for c in fresh),
                       pruned=sum(c.status == "pruned" for c in fresh))
        for c in fresh:
            if c.values is not None and c.status == "complete":
                self.best = min(self.best, c.cost)


# ---------------------------------------------------------------- results
@dataclass
class PartResult:
    """One part's tuning: its plants and runs, the start and the kept candidate (values, cost,
    the runs' costs and terms, pre-check), each restart's kept cost, the evaluations and what
    became of them."""

    plants: tuple[str, ...]
    run_labels: list[str]
    start: Candidate
    best: Candidate
    restart_costs: list[float]
    evaluations: int
    stats: dict[str, int]
    space: dict
    #: per restart, after each generation: (evaluations so far, wall seconds since the part
    #: started, the best complete cost so far)
    history: list[list[tuple[int, float, float]]] = field(default_factory=list)
    #: per restart, the candidate it kept
    kept: list[Candidate] = field(default_factory=list)

    @property
    def values(self) -> dict:
        return self.best.values or {}


@dataclass
class TuneResult:
    controller: str
    case: str
    seed: int
    budget: int
    parts: list[PartResult]
    params: Params
    restarts: int = 1
    aggregate: str = "mean"
    optimizer: str = DEFAULT_OPTIMIZER
    start_kind: str = "current"
    min_zeta: float = MIN_ZETA
    moving_margins: bool = False

    @property
    def start_cost(self) -> float:
        """The start's training cost J: the sum of the parts' costs."""
        return sum(p.start.cost for p in self.parts)

    @property
    def best_cost(self) -> float:
        """The tuned training cost J: the sum of the parts' costs."""
        return sum(p.best.cost for p in self.parts)

    @property
    def values(self) -> dict:
        """The tuned values (of the only part; several parts: of the first)."""
        return self.parts[0].values

    @property
    def evaluations(self) -> int:
        return sum(p.evaluations for p in self.parts)

    @property
    def restart_costs(self) -> list[float]:
        """Per restart, the sum over the parts of its kept cost."""
        return [sum(p.restart_costs[i] for p in self.parts) for i in range(self.restarts)]

    @property
    def run_labels(self) -> list[str]:
        return [label for p in self.parts for label in p.run_labels]

    @property
    def run_costs(self) -> list[float]:
        return [c for p in self.parts for c in p.best.run_costs]


def _context(params, controller, case, seed, min_zeta=MIN_ZETA,
             moving_margins: bool = False) -> _TuneContext:
    parts = training_parts(case)
    if controller not in CONTROLLERS and len(parts) > 1:
        # a plug-in has one [plugins.<name>] table for every plant: its arm part only
        parts = tuple(p for p in parts if "arm" in p.plants)
    for part in parts:
        for r in part.runs:
            variant_params(params, r.variant)       # a bad variant fails here, not in a task
    return _TuneContext(params, controller, seed, parts, min_zeta, moving_margins)


def _start_values(params: Params, controller: str, part: TrainingPart, space, start: str,
                  softest: Params) -> dict:
    """The start (``start``: "current" the parameters' values, "physics" the plant's)."""
    if start not in STARTS:
        raise UserError(f"--start {start!r} is not allowed; allowed: {', '.join(STARTS)}")
    plant = part.plants[0]
    if controller in CONTROLLERS:
        c = params.controller(controller, plant)
        if start == "current":
            return {k: getattr(c, k) for k in space}
        if not S.engineered(params, controller, plant):
            raise UserError(f"--start physics: {controller}'s published form has no "
                            "physics-based start; allowed: --start current (or the "
                            "engineered form)")
        from rnmujoco.experiments.search_space import physics_start
        plants = [variant_params(params, v) for pl, v in _check_variants(params, part)
                  if pl == plant]
        # the position-only form: its damping given as 0 and not searched
        damped = "active_damping_V_per_MPa" in space or c.active_damping_V_per_MPa > 0
        phys = physics_start(controller, softest, plant, plants, active_damping=damped)
        return {k: phys.get(k, getattr(c, k)) for k in space}
    choice = resolve_controller(controller)
    values = params.plugin(choice.label, choice.parameters or None)
    if start == "physics":
        phys = getattr(choice.factory, "physics_start", None)
        if callable(phys):
            phys = phys(params)
        if not phys:
            raise UserError(f"--start physics: controller {choice.label!r} declares no "
                            "physics_start; allowed: --start current, or a class attribute "
                            "physics_start = {key: value} (or a function of the parameters)")
        values = {**values, **phys}
    missing = [k for k in space if k not in values]
    if missing:
        raise UserError(f"controller {choice.label!r}: no start value for "
                        f"{', '.join(missing)}; allowed: declare them in its parameters "
                        f"= {{key: default}} or in [plugins.{choice.label}]")
    return {k: float(values[k]) for k in space}


def _softest(params: Params, part: TrainingPart, plant: str) -> Params:
    """The part's plant variant with the lowest model limit (its first hydraulic mode): the
    engineered forms' bounds and physics start are anchored on it."""
    variants = dict.fromkeys(r.variant for r in part.runs if r.plant == plant)
    if len(variants) <= 1:
        return variant_params(params, next(iter(variants), "nominal"))
    from rnmujoco.control.design import model_limit_rad_s
    return min((variant_params(params, v) for v in variants),
               key=lambda p: model_limit_rad_s(p, plant))


def _part_space(params: Params, controller: str, part: TrainingPart, keys):
    """The search space of ``controller`` on ``part`` (``keys``: a subset) and the plant
    variant it is anchored on."""
    from rnmujoco.control.controllers.plugins import check_plugin_tables
    check_plugin_tables(params, [controller])
    plant = "arm" if "arm" in part.plants else "bench"
    softest = _softest(params, part, plant)
    if controller in CONTROLLERS:
        space = S.search_space(controller, plant, softest)
    else:
        choice = resolve_controller(controller)
        space = S.plugin_space(choice)
        if not space:
            raise UserError(f"controller {choice.label!r} declares no search_space; allowed: "
                            "a class attribute search_space = {key: (low, high, 'log' or "
                            "'linear')}")
    if keys:
        unknown = [k for k in keys if k not in space]
        if unknown:
            raise UserError(f"--keys {','.join(unknown)}: not tuned parameters of {controller}; "
                            f"allowed: {', '.join(space)}")
        space = {k: space[k] for k in keys}
    return space, softest


def _check_options(budget, restarts, aggregate, optimizer, prune_factor):
    if not isinstance(restarts, int) or restarts < 1:
        raise UserError(f"--restarts {restarts!r} is not allowed; allowed: an integer >= 1")
    if aggregate not in AGGREGATES:
        raise UserError(f"--aggregate {aggregate!r} is not allowed; allowed: "
                        f"{', '.join(AGGREGATES)}")
    if optimizer not in OPTIMISERS:
        raise UserError(f"--optimizer {optimizer!r} is not allowed; allowed: "
                        f"{', '.join(OPTIMISERS)}")
    if not (isinstance(prune_factor, (int, float)) and math.isfinite(prune_factor)
            and (prune_factor == 0 or prune_factor >= 1)):
        raise UserError(f"--prune-factor {prune_factor!r} is not allowed; allowed: 0 (off) "
                        "or a number >= 1")
    if not isinstance(budget, int) or budget < 10:
        raise UserError(f"--budget {budget!r} is too small; allowed: an integer >= 10")


def tune(params: Params, controller: str, budget: int = 120, case: str = "arc-loads",
         seed: int = 0, workers: int = 1, progress=None, restarts: int = 1,
         keys: list[str] | None = None, aggregate: str = "mean",
         scheduler: str | None = None, optimizer: str = DEFAULT_OPTIMIZER,
         start: str = "current", precheck: bool = True, prune_factor: float = PRUNE_FACTOR,
         min_zeta: float = MIN_ZETA, moving_margins: bool = False) -> TuneResult:
    """Tune ``controller`` on training set ``case`` (module doc): per part, ``restarts``
    independent runs of ``optimizer`` (seeds seed, seed + 1, ...; the training case keeps
    ``seed``) of exactly ``budget`` evaluations each, the best kept. Every task runs on
    ``workers`` local processes (1: this process) or on the Dask cluster at ``scheduler``; the
    result is the same wherever the tasks ran. ``progress(n)`` gets the evaluations done so
    far (over all parts and restarts)."""
    _check_options(budget, restarts, aggregate, optimizer, prune_factor)
    ctx = _context(params, controller, case, seed, min_zeta, moving_margins)
    spaces = [_part_space(params, controller, part, keys) for part in ctx.parts]
    starts = [_start_values(params, controller, part, space, start, softest)
              for part, (space, softest) in zip(ctx.parts, spaces)]
    # the start's first run here, first: forked workers then start with its imports and
    # compiled kernels loaded instead of loading them each (about 3 s of CPU apiece)
    first_values = None if start == "current" else starts[0]
    first = _run_task(ctx, 0, first_values, 0)
    pool = make_pool(_task, ctx, workers, scheduler)
    done_total = [0]
    lock = threading.Lock()

    def counter(n):
        with lock:
            done_total[0] += n
            if progress is not None and n:
                progress(done_total[0])
    results = []
    tuned = params
    try:
        for i, part in enumerate(ctx.parts):
            space, _ = spaces[i]
            results.append(_tune_part(pool, ctx, i, space, starts[i] if start != "current"
                                      else None, starts[i], budget, restarts, seed, aggregate,
                                      optimizer, precheck, prune_factor, counter,
                                      first if i == 0 else None))
            tuned = with_values(tuned, controller, part.plants, results[-1].values)
    except BaseException:
        pool.close(cancel=True)
        raise
    pool.close()
    return TuneResult(controller, case, seed, budget, results, tuned, restarts, aggregate,
                      optimizer, start, min_zeta, moving_margins)


def _tune_part(pool, ctx, i, space, start_values, start_point, budget, restarts, seed,
               aggregate, optimizer, precheck, prune_factor, counter, first) -> PartResult:
    part = ctx.parts[i]
    variants = _check_variants(ctx.params, part)
    stats = _Stats()

    def evaluator(count=counter):
        return _Evaluator(pool, ctx, i, space, aggregate, precheck, prune_factor, variants,
                          count, stats)
    # the start: the parameters as given (None) or the physics-based values, run whole
    start_ev = evaluator(lambda n: None)
    if first is not None:                       # its first run is done
        st = Candidate(start_values, math.nan, [None] * start_ev.n_runs,
                       [None] * start_ev.n_runs)
        st.run_costs[0], st.run_terms[0] = first
        start_ev._run([st], lambda c: range(1, start_ev.n_runs))
        start_ev._checks([st])
        v = start_ev._violation(st)
        if v > 0:
            st.cost, st.status = REJECTED * (1.0 + v), "rejected"
        else:
            start_ev._finish(st)
    else:
        start_ev.precheck = False
        st = start_ev.evaluate([start_values])[0]
    x0 = np.array(S.to_unit(space, start_point), dtype=float)
    bounds = S.unit_bounds(space)
    choices = S.integer_indices(space)

    t0 = time.perf_counter()
    history: list[list] = [[] for _ in range(restarts)]

    def one_restart(k: int):
        ev = evaluator()
        ev.best = st.cost if st.status == "complete" else math.inf
        best = [None]

        def evaluate(xs, mu):
            cands = ev.evaluate([S.from_unit(space, x) for x in xs], mu)
            for c in cands:
                if c.status == "complete" and (best[0] is None or c.cost < best[0].cost):
                    best[0] = c
            n = (history[k][-1][0] if history[k] else 0) + len(xs)
            so_far = min(st.cost, best[0].cost if best[0] is not None else math.inf)
            history[k].append((n, time.perf_counter() - t0, so_far))
            return [c.cost for c in cands]
        if optimizer in ("cma", "lq-cma"):
            run_cma(evaluate, x0, bounds, choices, budget, seed + k,
                    feasible=lambda xs: ev.feasible([S.from_unit(space, x) for x in xs]),
                    surrogate=optimizer == "lq-cma")
        else:
            run_de(evaluate, x0, bounds, budget, seed + k)
        b = best[0]
        return b if b is not None and b.cost < st.cost else st
    if pool.workers == 1 or restarts == 1:
        kept = [one_restart(k) for k in range(restarts)]
    else:                  # side by side: the restarts wait on their tasks, the pool stays busy
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(restarts, thread_name_prefix="tune") as ex:
            kept = [f.result() for f in [ex.submit(one_restart, k) for k in range(restarts)]]
    best = min(kept, key=lambda c: c.cost)
    if best.values is None:                     # the start kept: its values as given
        best = Candidate(dict(start_point), best.cost, best.run_costs, best.run_terms,
                         best.checks, best.status)
    return PartResult(part.plants, [r.label for r in part.runs], st, best,
                      [c.cost for c in kept], budget * restarts, stats.as_dict(), space,
                      history, kept)


# ---------------------------------------------------------------- evaluation alone
@dataclass
class Evaluation:
    """``tune --evaluate``: the given parameters' cost per part, run and term, and their
    pre-check."""

    controller: str
    case: str
    parts: list[PartResult]

    @property
    def cost(self) -> float:
        return sum(p.best.cost for p in self.parts)


def evaluate(params: Params, controller: str, case: str = "arc-loads", seed: int = 0,
             aggregate: str = "mean", workers: int = 1, scheduler: str | None = None,
             start: str = "current", min_zeta: float = MIN_ZETA,
             moving_margins: bool = False) -> Evaluation:
    """The training cost of ``params`` (``start`` "physics": of the physics-based values) on
    ``case`` without optimising: per part its runs' costs and terms and its pre-check."""
    if aggregate not in AGGREGATES:
        raise UserError(f"--aggregate {aggregate!r} is not allowed; allowed: "
                        f"{', '.join(AGGREGATES)}")
    ctx = _context(params, controller, case, seed, min_zeta, moving_margins)
    pool = make_pool(_task, ctx, workers, scheduler)
    parts = []
    try:
        for i, part in enumerate(ctx.parts):
            space, softest = _part_space(params, controller, part, None)
            values = (None if start == "current" else
                      _start_values(params, controller, part, space, start, softest))
            ev = _Evaluator(pool, ctx, i, space, aggregate, False, 0.0,
                            _check_variants(params, part), lambda n: None, _Stats())
            c = ev.evaluate([values])[0]
            parts.append(PartResult(part.plants, [r.label for r in part.runs], c, c, [c.cost],
                                    0, {}, space))
    except BaseException:
        pool.close(cancel=True)
        raise
    pool.close()
    return Evaluation(resolve_controller(controller).label, case, parts)


def cost(params: Params, controller: str, case: str = "arc-loads", seed: int = 0,
         aggregate: str = "mean") -> float:
    """The training cost J of ``controller`` with ``params`` on ``case`` (module doc; the sum
    over the parts, a rejected pre-check included)."""
    return evaluate(params, controller, case, seed, aggregate).cost


# ---------------------------------------------------------------- the tuned file
def _fmt(v) -> str:
    return f"{v!r}" if not isinstance(v, str) else f'"{v}"'


def params_to_toml(result: TuneResult) -> str:
    """The tuned sections as a TOML file that ``--params`` accepts."""
    from rnmujoco.outputs import provenance
    prov = provenance(result.params, result.seed)
    made_by = resolve_controller(result.controller).provenance(result.params)
    dirty = " (uncommitted changes)" if prov["git_dirty"] else ""
    commit = f"; git commit {prov['git_commit']}{dirty}" if prov["git_commit"] else ""
    lines = [
        f"# rnmujoco {prov['version']}{commit}; command: {prov['command_line']}",
        f"# controller {made_by['label']}: provenance sha256 {made_by['sha256']}"
        + (f"; file {made_by['file']} sha256 {made_by['file_sha256']}"
           if made_by.get("file_sha256") else ""),
        f"# base parameters: {prov['params_file'] or 'defaults'}; tuned parameters sha256 "
        f"{result.params.sha256}; seed {result.seed}",
        f"# rnmujoco tune --controller {result.controller} --case {result.case} "
        f"--budget {result.budget} --seed {result.seed} --optimizer {result.optimizer} "
        f"--start {result.start_kind}"
        + (f" --restarts {result.restarts}" if result.restarts > 1 else "")
        + (f" --aggregate {result.aggregate}" if result.aggregate != "mean" else "")
        + (f" --min-zeta {result.min_zeta:g}" if result.min_zeta != MIN_ZETA else "")
        + (" --moving-margins" if result.moving_margins else ""),
    ]
    for part in result.parts:
        name = "+".join(part.plants)
        lines.append(
            f"# {name}: training cost J ({result.aggregate} over the training runs): start "
            f"{part.start.cost:.10g} -> tuned {part.best.cost:.10g} ({part.evaluations} "
            "evaluations" + (f"; per restart: {', '.join(f'{c:.10g}' for c in part.restart_costs)}"
                             if result.restarts > 1 else "") + ")")
        lines.append(f"# {name}: tuned J per training run: " + "; ".join(
            f"{label} {c:.6g}" for label, c in zip(part.run_labels, part.best.run_costs)))
    if result.controller not in CONTROLLERS:
        label = resolve_controller(result.controller).label
        lines.append(f"[plugins.{label}]")
        for k, v in result.params.plugin(label).items():
            lines.append(f"{k} = {_fmt(v)}")
        return "\n".join(lines) + "\n"
    for part in result.parts:
        for plant in part.plants:
            c = result.params.controller(result.controller, plant)
            lines.append(f"[controllers.{result.controller}"
                         + (".bench]" if plant == "bench" else "]"))
            for k, v in vars(c).items():
                lines.append(f"{k} = {_fmt(v)}")
    return "\n".join(lines) + "\n"


def terms_table(part: PartResult, which: str = "best") -> list[str]:
    """A part's cost per run and term as text lines (``which``: "best" or "start")."""
    c = part.best if which == "best" else part.start
    width = max(len(label) for label in part.run_labels)
    head = f"  {'run':<{width}} " + " ".join(f"{t:>11}" for t in TERMS) + f" {'total':>11}"
    lines = [head]
    for label, total, terms in zip(part.run_labels, c.run_costs, c.run_terms):
        if total is None:
            lines.append(f"  {label:<{width}} " + " ".join(f"{'-':>11}" for _ in TERMS)
                         + f" {'not run':>11}")
        elif terms is None:
            lines.append(f"  {label:<{width}} " + " ".join(f"{'-':>11}" for _ in TERMS)
                         + f" {'diverged':>11}")
        else:
            lines.append(f"  {label:<{width}} " + " ".join(f"{terms[t]:11.4f}" for t in TERMS)
                         + f" {total:11.4f}")
    if c.status == "complete":
        lines.append(f"  margin term (in J): {c.margin:.4f}")
    for ch in c.checks:
        z = "" if ch.zeta is None else f", first-mode zeta {ch.zeta:.3f}"
        lines.append(f"  pre-check {ch.plant} {ch.variant}: Ms {ch.ms:.3f}{z}"
                     + (" (violated)" if ch.violation > 0 else ""))
    return lines


# the search space as the tests and benchmarks name it
def _tuned_space(params: Params, controller: str, case: str, keys=None):
    ctx = _context(params, controller, case, 0)
    space, softest = _part_space(params, controller, ctx.parts[0], keys)
    return space, _start_values(params, controller, ctx.parts[0], space, "current", softest)


__all__ += ["terms_table", "TrainingRun", "training_runs"]
