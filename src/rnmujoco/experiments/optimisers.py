"""The optimisers ``rnmujoco tune`` drives, generation by generation, over the unit
coordinates of :mod:`rnmujoco.experiments.search_space`: CMA-ES (the ``cma`` package, pycma)
and differential evolution (scipy). Both get exactly the budget: a population size that
divides it, budget / population generations, no early stop.

* ``cma``: the (mu/mu_w, lambda) CMA-ES from the start with step size :data:`CMA_SIGMA0` (a
  fifth of every parameter's range: x2.5 on a parameter spanning two decades), lambda the
  divisor of the budget nearest pycma's default 4 + 3 ln n; bounds by pycma's
  BoundTransform; a mode switch is an integer coordinate (its options 0..m-1, the value the
  nearest option) whose standard deviation stays at least :data:`CHOICE_MIN_STD`, so that the
  search keeps trying the other option (pycma's lower bound for integer variables; its
  integer centering is not used: it draws from numpy's global generator, which restarts
  side by side on threads would share). Negative ("active") covariance updates are off, so
  only the best mu of a generation, in their order, move the search: the pruning (tuning.py)
  completes any candidate it stopped that could be among them, and the path is then the
  one without pruning. Each restart draws from its own seeded numpy Generator.
* ``lq-cma``: the same CMA-ES with pycma's linear-quadratic global surrogate (lq-CMA-ES,
  Hansen 2019, ``cma.fitness_models.SurrogatePopulation``): each generation is ranked by a
  model fitted to the candidates run so far (linear, then diagonal, then full quadratic in
  the unit coordinates, weighted by rank), and only as many candidates are run, best-ranked
  first, as it takes the model's ranking of the run ones to agree with theirs (Kendall's
  tau); the others get the model's value. The budget counts the candidates run, so a
  generation costs 1 to lambda of it and the search gets more generations from the same
  runs. Candidates are run one at a time (the model picks the next), so no pruning.
* ``de``: scipy's differential_evolution, a seeded Latin-hypercube population with the start
  in slot 0, the population the divisor of the budget nearest 20 (at least 5), the
  generation handed over at once (``updating="deferred"``), no polishing.

``evaluate(xs, mu)`` returns the costs of a generation's candidates; ``mu`` is the number of
best candidates the optimiser's update uses (CMA-ES), None if every cost matters (DE's
selection compares each trial with its own target).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from rnmujoco.errors import UserError

__all__ = ["OPTIMISERS", "population_for", "cma_population_for", "run_cma", "run_de",
           "CMA_SIGMA0", "CHOICE_MIN_STD"]

OPTIMISERS = ("cma", "lq-cma", "de")
POPULATION = 20                   # DE
CMA_SIGMA0 = 0.2                  # unit coordinates: a fifth of every range
CHOICE_STD = 0.35                 # a switch's starting standard deviation (coordinate units)
CHOICE_MIN_STD = 0.2              # and its floor
MU_FRACTION = 0.25                # CMA-ES's parents: the best quarter of each generation


def CMA_MU(lam: int) -> int:
    return max(2, int(round(MU_FRACTION * lam)))


def population_for(budget: int) -> int:
    """The DE population size for ``budget`` evaluations: the divisor of ``budget`` nearest
    to 20 (at least 5), so that generations x population == budget exactly."""
    if budget < 10:
        raise UserError(f"--budget {budget} is too small; allowed: an integer >= 10")
    divisors = [d for d in range(5, budget // 2 + 1) if budget % d == 0] or [budget]
    return min(divisors, key=lambda d: (abs(d - POPULATION), -d))


def cma_population_for(budget: int, dimension: int) -> int:
    """CMA-ES's lambda for ``budget``: the divisor of ``budget`` nearest pycma's default
    4 + floor(3 ln n) (at least 4, at most budget / 2: two generations or more)."""
    if budget < 10:
        raise UserError(f"--budget {budget} is too small; allowed: an integer >= 10")
    default = 4 + int(3 * math.log(max(dimension, 1)))
    divisors = [d for d in range(4, budget // 2 + 1) if budget % d == 0] or [budget]
    return min(divisors, key=lambda d: (abs(d - default), -d))


#: rounds of resampling an infeasible candidate before it goes to the evaluation rejected
RESAMPLE_ROUNDS = 10


class _BudgetSpent(Exception):
    """lq-CMA-ES asked for a run beyond the budget: the search ends there."""


def run_cma(evaluate: Callable, x0, bounds, choices: list[int], budget: int, seed: int,
            feasible: Callable | None = None, surrogate: bool = False):
    """One CMA-ES run of exactly ``budget`` evaluations from ``x0`` (module doc); with
    ``feasible(xs) -> [bool]`` (the cheap pre-check), a sample that fails it is replaced by a
    new one from the same distribution, up to RESAMPLE_ROUNDS times (the resampling of
    infeasible solutions, the constraint handling for a known, cheap constraint: the
    generation the update sees lies in the feasible set, as a truncated Gaussian). With
    ``surrogate`` the lq-CMA-ES of the module doc: ``budget`` candidates run, the
    generations as many as they last. Returns the number of candidates run."""
    import cma
    import cma.fitness_models
    n = len(x0)
    lam = cma_population_for(budget, n)
    rng = np.random.default_rng(seed)
    stds = [CHOICE_STD / CMA_SIGMA0 if i in choices else 1.0 for i in range(n)]
    minstd = [CHOICE_MIN_STD if i in choices else 0.0 for i in range(n)]
    opts = {"bounds": [[b[0] for b in bounds], [b[1] for b in bounds]], "popsize": lam,
            "CMA_active": False, "CMA_stds": stds, "minstd": minstd, "CMA_mu": CMA_MU(lam),
            "seed": np.nan, "randn": lambda *shape: rng.standard_normal(shape),
            "verbose": -9, "verb_log": 0, "verb_disp": 0, "verb_filenameprefix": "",
            "tolfun": 0.0, "tolx": 0.0, "tolfunhist": 0.0, "tolflatfitness": math.inf,
            "tolstagnation": math.inf, "tolconditioncov": math.inf, "tolupsigma": math.inf,
            "maxiter": math.inf, "maxfevals": math.inf}
    es = cma.CMAEvolutionStrategy(list(np.clip(x0, [b[0] for b in bounds],
                                               [b[1] for b in bounds])), CMA_SIGMA0, opts)
    mu = int(es.sp.weights.mu)
    spent = [0]

    def one(x):                       # a true evaluation for the surrogate, within the budget
        if spent[0] >= budget:
            raise _BudgetSpent
        spent[0] += 1
        # the model fits log J: the costs span 10 to 1e6 (a diverged run), and CMA-ES
        # uses ranks only
        return math.log(evaluate([np.asarray(x, dtype=float)], None)[0])
    model = None
    if surrogate:
        model = cma.fitness_models.SurrogatePopulation(one)
        # sized for a whole generation from the start: a generation thinned by rejections
        # followed by a full one would otherwise reset the model
        model.model.settings.max_absolute_size = model.settings.model_max_size_factor * lam
    generation = 0
    # with the surrogate a generation runs 1 to lambda candidates, none if the pre-check
    # rejected all of it: at most ``budget`` generations, so such a search still ends
    while (spent[0] < budget and generation < budget) if surrogate \
            else (generation < budget // lam):
        generation += 1
        xs = [np.asarray(x, dtype=float) for x in es.ask()]
        ok = [True] * len(xs)
        if feasible is not None:
            ok = list(feasible(xs))
            for _round in range(RESAMPLE_ROUNDS):
                bad = [i for i, o in enumerate(ok) if not o]
                if not bad:
                    break
                new = [np.asarray(x, dtype=float) for x in es.ask(number=len(bad))]
                for i, x in zip(bad, new):
                    xs[i] = x
                for i, o in zip(bad, feasible(new)):
                    ok[i] = o
        if model is None:
            fs = evaluate(xs, mu)
        else:
            # the model sees the feasible ones only (a rejected candidate's cost is a
            # penalty, not a value of the function it fits); the rest rank below them
            good = [i for i, o in enumerate(ok) if o]
            try:
                f_good = model([xs[i] for i in good]) if good else []
            except _BudgetSpent:
                break
            worst = max(f_good, default=0.0)
            fs = [worst + 1.0 + i for i in range(len(xs))]
            for i, f in zip(good, f_good):
                fs[i] = f
        es.tell(xs, fs)
    return spent[0] if surrogate else budget


def run_de(evaluate: Callable, x0, bounds, budget: int, seed: int):
    """One DE run of exactly ``budget`` evaluations (module doc)."""
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc
    pop = population_for(budget)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    init = qmc.scale(qmc.LatinHypercube(d=len(bounds), seed=seed).random(pop), lo, hi)
    init[0] = np.clip(x0, lo, hi)

    def one(x):
        return evaluate([np.asarray(x, dtype=float)], None)[0]

    def population_map(func, xs):        # the generation at once (updating="deferred")
        if getattr(func, "f", None) is not one:
            return list(map(func, xs))
        return evaluate([np.asarray(x, dtype=float) for x in xs], None)

    res = differential_evolution(one, list(zip(lo, hi)), maxiter=budget // pop - 1, seed=seed,
                                 polish=False, init=init, tol=0.0, atol=0.0,
                                 workers=population_map, updating="deferred")
    return int(res.nfev)
