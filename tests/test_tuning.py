"""Tuning: reproducible for a seed, never worse than the start on its training cost, the same
result wherever its tasks run, and the pre-check and the pruning leave the result unchanged."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rnmujoco.experiments import tuning as U
from rnmujoco.experiments.tuning import cost, params_to_toml, tune
from rnmujoco.params import load_params

ROOT = Path(__file__).resolve().parents[1]
# the machinery on short training runs (conftest.short_training); the whole cases' costs are
# the results' (docs/tuning.md)
pytestmark = pytest.mark.usefixtures("short_training")


@pytest.fixture(scope="module")
def results(params, short_training):
    return [tune(params, "pid", budget=12, case="square", seed=3) for _ in range(2)]


def test_tuning_is_reproducible_for_a_seed(results):
    a, b = results
    assert a.values == b.values and a.best_cost == b.best_cost


def test_tuned_is_never_worse_than_start(results, params):
    r = results[0]
    assert r.best_cost <= r.start_cost
    assert r.start_cost == pytest.approx(cost(params, "pid", "square"), rel=1e-12)
    assert cost(r.params, "pid", "square") == pytest.approx(r.best_cost, rel=1e-12)
    assert r.evaluations == 12          # exactly the budget


def test_tuned_toml_round_trips_through_params(results, tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(params_to_toml(results[0]))
    p = load_params(f)
    # trained on a bench case: the bench sub-table holds the result, the arm keeps its values
    assert p.controller("pid", "bench").kp == results[0].values["kp"]
    assert p.controller("pid", "arm") == load_params().controller("pid", "arm")
    assert "rnmujoco" in f.read_text().splitlines()[0]
    assert tomllib.loads(f.read_text())["controllers"]["pid"]["bench"]["ki"] == \
        results[0].values["ki"]
    # every tuned float is written short: 6 significant digits, the value evaluated
    for v in results[0].values.values():
        if isinstance(v, float) and v != 0.0:
            assert len(repr(v).replace(".", "").lstrip("0").split("e")[0]) <= 7, v


def test_each_training_case_tunes_its_own_plant(params):
    from rnmujoco.experiments.training import training_parts
    from rnmujoco.experiments.tuning import training_plants, with_values
    assert training_plants("arc") == ("arm",)
    assert training_plants("arc-loads") == ("arm",)
    assert training_plants("square") == ("bench",)
    assert training_plants("square+arc") == ("arm", "bench")
    assert training_plants("comparison") == ("arm", "bench")
    assert [p.plants for p in training_parts("comparison")] == [("arm",), ("bench",)]
    assert [p.plants for p in training_parts("square+arc")] == [("arm", "bench")]
    arm = with_values(params, "pid", "arc", {"kp": 7.0})
    assert arm.controller("pid", "arm").kp == 7.0
    assert arm.controller("pid", "bench").kp == params.controller("pid", "bench").kp
    both = with_values(params, "pid", "square+arc", {"kp": 7.0})
    assert both.controller("pid", "arm").kp == both.controller("pid", "bench").kp == 7.0


def test_published_observer_bandwidths_stay_below_the_arms_first_hydraulic_mode(
        published_params):
    from rnmujoco.analysis import verification as V
    from rnmujoco.experiments.search_space import OMEGA_O_MAX_RAD_S, search_space
    # the first hydraulic mode with the head held by its pin (the small-signal mode)
    first_mode = min(min(w[0] for w in V.arm_modes_on_arc(published_params, load).values())
                     for load in (0.0, 500.0, 1000.0))
    assert OMEGA_O_MAX_RAD_S["arm"] < first_mode
    for name in ("adrc", "tf-adrc"):
        assert search_space(name, "arm", published_params)["omega_o_rad_s"].hi == \
            OMEGA_O_MAX_RAD_S["arm"]


@pytest.mark.parametrize("plant", ["arm", "bench"])
def test_engineered_bounds_come_from_the_plant_and_hold_the_physics_start(params, plant):
    """b0 within x0.5-x2 of physics, omega_o up to w_lim (the first hydraulic mode over the
    training loads, or the spool's corner), the TD limit at least twice the reference's peak
    acceleration, the active damping from 0 (off); the physics-based start lies inside, every
    mode switch is searched. A softer plant lowers the bounds."""
    from rnmujoco.analysis import verification as V
    from rnmujoco.control.design import model_limit_rad_s, peak_reference_acceleration_V_s2
    from rnmujoco.experiments.search_space import physics_start, search_space
    w_lim = model_limit_rad_s(params, plant)
    if plant == "arm":
        modes = min(min(w[0] for w in V.arm_modes_on_arc(params, load).values())
                    for load in (0.0, 500.0, 1000.0))
        assert w_lim <= modes + 1e-9                 # 11 poses over the arc: at most the 3
    for name in ("pid", "fuzzy-pid", "adrc", "tf-adrc"):
        space = search_space(name, plant, params)
        start = physics_start(name, params, plant)
        assert set(start) >= set(space) - {"ku_V"}, name
        for key, d in space.items():
            if key not in start:
                continue
            if d.is_choice:
                assert start[key] in d.options, (name, key)
            else:
                assert d.lo <= start[key] <= d.hi, (name, key, start[key], d)
        assert space["active_damping_V_per_MPa"].lo == 0.0
        assert space["gain_model"].options == ("nominal", "load")
        if name in ("adrc", "tf-adrc"):
            assert (space["b0_scale"].lo, space["b0_scale"].hi) == (0.5, 2.0)
            assert space["omega_o_rad_s"].hi == pytest.approx(w_lim)
            assert space["td_r0"].lo == pytest.approx(
                2 * peak_reference_acceleration_V_s2(params, plant))
            assert {"feedback_law", "td_feedforward", "spool_lag_model"} <= set(space)
        else:
            assert (space["kv_scale"].lo, space["kv_scale"].hi) == (0.5, 2.0)
        if name == "tf-adrc":
            assert space["fuzzy_mode"].options == ("schedule", "paper")
    soft = params.replace("hydraulics", dead_volume_cap_m3=3e-3, dead_volume_rod_m3=3e-3)
    if plant == "arm":       # 3 L of oil per side under compression: a lower mode, lower bounds
        assert (search_space("adrc", plant, soft)["omega_o_rad_s"].hi
                < 0.9 * search_space("adrc", plant, params)["omega_o_rad_s"].hi)


def test_the_bench_starts_without_active_damping_its_valve_is_slower_than_its_mode(params):
    """The bench's first mode (~680 rad/s) is above the spool's corner (200 rad/s): its start
    has no active damping; the arm's (22 rad/s) is below: its start has."""
    from rnmujoco.control.design import active_damping_start_V_per_MPa
    assert active_damping_start_V_per_MPa(params, "bench") == 0.0
    assert active_damping_start_V_per_MPa(params, "arm") > 0.0


def test_the_cost_prices_a_slow_mode(published_params):
    """The published ADRC's 2 rad/s swing after the turnaround (the whole 20 s arc) costs
    through the slow term: 20 x its 0.1-1 Hz error per cylinder."""
    from rnmujoco.analysis.metrics import slow_error_rms
    from rnmujoco.experiments.cost import W_SLOW, run_terms
    from rnmujoco.experiments.training import TrainingRun, run_scenarios
    from rnmujoco.simulation.runner import run_scenario
    (sc,) = run_scenarios(TrainingRun("arc", 500.0), published_params, 0).values()
    rec = run_scenario(sc, "adrc", published_params, record_terms=False)
    terms = run_terms(rec, sc, published_params)
    dt = float(sc.t_s[1] - sc.t_s[0])
    slow = sum(slow_error_rms(rec.data[c]["ref_m"] - rec.data[c]["pos_m"], dt) * 1e3
               for c in sc.cylinders)
    assert terms["slow"] == pytest.approx(W_SLOW * slow, rel=1e-12)
    assert terms["slow"] > 50.0


def test_the_effort_term_is_the_command_beyond_the_feedforward_and_the_holding(params):
    """A command that is the planned velocity through the physical gain plus a constant
    (the holding command) costs no effort; plus a 1 Hz sine of 1 % of u_max RMS, 50 x 1 % per
    cylinder."""
    from rnmujoco.control.design import nominal_velocity_gain_per_V
    from rnmujoco.experiments.cost import run_terms
    from rnmujoco.simulation.scenarios import make_scenario
    sc = make_scenario("arc", None, 1e-3, 0, 500.0)
    h = params.hydraulics
    data, umax = {}, 300.0
    for c in sc.cylinders:
        vel = sc.reference_vel_m_s[c]
        u = h.transducer_gain_V_m * vel / nominal_velocity_gain_per_V(h) + 20.0
        data[c] = {"ref_m": sc.reference_m[c], "pos_m": sc.reference_m[c], "u_ctrl_V": u,
                   "vel_m_s": vel, "ref_vel_m_s": vel}

    class Rec:
        complete = True
        info = {"u_limit_V": {c: umax for c in sc.cylinders}}
    Rec.data = data
    assert run_terms(Rec, sc, params)["effort"] == pytest.approx(0.0, abs=1e-6)
    wave = 0.01 * umax * math.sqrt(2) * np.sin(2 * math.pi * 1.0 * sc.t_s)
    for c in sc.cylinders:
        data[c] = {**data[c], "u_ctrl_V": data[c]["u_ctrl_V"] + wave}
    assert run_terms(Rec, sc, params)["effort"] == pytest.approx(2 * 50 * 0.01, rel=2e-3)


@pytest.mark.parametrize("budget", [10, 12, 37, 120, 300, 301])
def test_every_controller_gets_exactly_the_budget(budget):
    from rnmujoco.experiments.optimisers import cma_population_for, population_for
    for pop in (population_for(budget), *(cma_population_for(budget, n) for n in (3, 8, 19))):
        assert pop >= 4 and budget % pop == 0 and budget // pop >= 1


@pytest.mark.parametrize("optimizer", ["cma", "lq-cma", "de"])
def test_equal_evaluations_for_different_dimensions(params, optimizer):
    # the PID's and the fuzzy PID's spaces differ in size: the same count of candidates
    for name in ("pid", "fuzzy-pid"):
        r = tune(params, name, budget=10, case="square", optimizer=optimizer)
        assert r.evaluations == 10
        assert r.parts[0].history[0][-1][0] == 10     # ... and that many were evaluated


def test_the_surrogate_finds_more_of_a_quadratic_from_the_same_runs():
    """lq-CMA-ES against CMA-ES on an 8-D ellipsoid (axis scales 1 to 1000) in the unit box,
    120 runs each from the centre, four seeds: the excess over the minimum the search ends at,
    mean over seeds (measured 0.45 against 1.74)."""
    from rnmujoco.experiments.optimisers import run_cma
    n = 8
    centre, scale = np.linspace(0.3, 0.7, n), 10.0 ** np.linspace(0, 3, n)
    excess = {}
    for surrogate in (False, True):
        found = []
        for seed in range(4):
            seen = []

            def f(xs, mu):
                out = [1.0 + float(np.sum(scale * (np.asarray(x) - centre) ** 2)) for x in xs]
                seen.extend(out)
                return out
            assert run_cma(f, np.full(n, 0.5), [(0.0, 1.0)] * n, [], 120, seed,
                           surrogate=surrogate) == 120 == len(seen)
            found.append(min(seen) - 1.0)
        excess[surrogate] = float(np.mean(found))
    assert excess[True] < 0.5 * excess[False]


def test_the_physics_start_is_the_designs_and_the_published_forms_have_none(params,
                                                                           published_params):
    from rnmujoco.experiments.search_space import physics_start
    r = tune(params, "pid", budget=10, case="square", start="physics")
    want = physics_start("pid", params, "bench")
    assert r.parts[0].start.values == {k: want[k] for k in r.parts[0].space}
    with pytest.raises(U.UserError, match="published form has no physics-based start"):
        tune(published_params, "pid", budget=10, case="square", start="physics")


@pytest.fixture(scope="module")
def serial_restarts(params, short_training):
    return tune(params, "pid", budget=10, case="square", seed=5, workers=1, restarts=2)


def test_restarts_keep_the_best_of_independent_seeded_runs(params, serial_restarts):
    one = [tune(params, "pid", budget=10, case="square", seed=5 + i) for i in range(2)]
    both = serial_restarts                   # seeds 5 and 6 in one call
    assert both.restart_costs == [r.best_cost for r in one]
    assert both.best_cost == min(r.best_cost for r in one)
    assert both.evaluations == 20
    assert "--restarts 2" in params_to_toml(both)


# ------------------------------------------------------------------ pre-check and pruning
@pytest.fixture(scope="module")
def pruned_and_reference(params, short_training):
    """The arm's PID, CMA-ES from the physics start, on a small part: a whole hold run on the
    low-friction plant first (where a ringing loop shows), then two arcs (3 s here); with the
    pre-check and pruning (factor 1.2), and the reference without either."""
    from rnmujoco.experiments.training import TrainingPart, TrainingRun
    part = TrainingPart(("arm",), (TrainingRun("hold", 1000.0, "low-friction", "start"),
                                   TrainingRun("arc", 500.0), TrainingRun("arc", 1000.0, "soft")))
    full = U.run_scenarios

    def scenarios(run, p, seed):          # the hold run whole: its window starts at 5 s
        from rnmujoco.experiments import training
        return training.run_scenarios(run, p, seed) if run.case == "hold" else full(run, p,
                                                                                      seed)
    kw = dict(budget=24, case="arc", seed=2, start="physics",
              keys=["kp", "ki", "active_damping_V_per_MPa", "active_damping_corner_rad_s"])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(U, "training_parts", lambda case: (part,))
        mp.setattr(U, "run_scenarios", scenarios)
        return (tune(params, "pid", **kw, prune_factor=1.2),
                tune(params, "pid", **kw, precheck=False, prune_factor=0.0))


def test_the_precheck_and_the_pruning_leave_the_result_unchanged(pruned_and_reference):
    fast, ref = pruned_and_reference
    assert fast.values == ref.values and fast.best_cost == ref.best_cost
    assert fast.parts[0].best.run_costs == ref.parts[0].best.run_costs
    s, r = fast.parts[0].stats, ref.parts[0].stats
    assert s["rejected"] == r["rejected"] > 0          # the same candidates rejected ...
    assert s["pruned"] > 0 and r["pruned"] == 0         # ... some stopped early ...
    assert s["runs"] < r["runs"]                         # ... fewer runs simulated


def test_the_kept_candidate_keeps_its_margins_on_every_plant(params, pruned_and_reference):
    """Ms <= 2 and zeta >= 0.05 (held points) on both linear plants of the part: the
    low-friction plant's held model is the nominal one (it has no dry friction), and the
    nominal arc run stands for both (with --moving-margins its moving points slide against
    the arc's friction)."""
    best = pruned_and_reference[0].parts[0].best
    assert {(c.plant, c.variant) for c in best.checks} == {("arm", "nominal"), ("arm", "soft")}
    assert all(c.ms <= 2.0 and c.zeta >= 0.05 for c in best.checks)


def test_the_moving_margins_reject_what_only_the_held_ones_pass(params):
    """The ADRC's values of the previous tuning (held points only) keep Ms <= 2 held on the
    nominal plant but not while moving (the clamp head's swing on its sliding pin, 0.64 Hz on
    DE): the pre-check with the moving points rejects them, without it they pass."""
    from rnmujoco.experiments.training import TrainingPart, TrainingRun
    part = TrainingPart(("arm",), (TrainingRun("hold", 500.0, "low-friction", "middle"),
                                   TrainingRun("arc", 500.0)))
    values = {"omega_o_rad_s": 7.535, "omega_c_rad_s": 1.499, "b0_scale": 1.035,
              "td_r0": 237.6, "active_damping_V_per_MPa": 10.6,
              "active_damping_corner_rad_s": 0.0136}
    checks = {}
    for moving in (False, True):
        ctx = U._TuneContext(params, "adrc", 0, (part,), moving_margins=moving)
        (variant,) = U._check_variants(params, part)
        assert variant == ("arm", "nominal")
        checks[moving] = U._check_task(ctx, 0, values, variant[1], "arm")
    assert checks[False].violation == 0.0 and checks[False].ms <= 2.0
    assert checks[True].ms > 2.0 and checks[True].violation > 0.0
    assert checks[True].zeta == checks[False].zeta           # zeta: the held points'


def test_tune_takes_the_moving_margins(capsys):
    """``tune --evaluate --moving-margins`` prints the pre-check's Ms over the held and the
    moving points (the shipped PID's largest, 2.579, is moving: the head's swing on DE at 2.5 s
    with 1000 kg, so the check is violated); without it over the held points only (1.374)."""
    import re

    from rnmujoco.cli import main
    ms = {}
    for label, flag in (("moving", ["--moving-margins"]), ("held", [])):
        assert main(["tune", "--controller", "pid", "--case", "arc", "--evaluate",
                     "--workers", "1", *flag]) == 0
        ms[label] = float(re.search(r"pre-check arm \S+: Ms ([0-9.]+)",
                                    capsys.readouterr().out).group(1))
    assert ms["moving"] == pytest.approx(2.579, abs=2e-3)
    assert ms["held"] == pytest.approx(1.374, abs=2e-3)


# ------------------------------------------------------------------ training sets, at scale
def test_training_sets_are_lists_of_runs():
    from rnmujoco.experiments.training import TrainingRun, training_plants, training_runs
    assert training_runs("arc-loads") == tuple(TrainingRun("arc", kg) for kg in (0, 500, 1000))
    robust = training_runs("arc-robust")
    assert [(r.load_kg, r.variant) for r in robust] == [
        (0, "nominal"), (500, "nominal"), (1000, "nominal"),
        (0, "soft"), (500, "soft"), (1000, "soft")]
    assert training_plants("arc-robust") == ("arm",)
    assert training_runs("square") == (TrainingRun("square"),)
    assert training_runs("square+arc") == (TrainingRun("square"), TrainingRun("arc"))
    assert robust[3].label == "arc 0 kg soft"
    comp = training_runs("comparison")
    assert [r.label for r in comp[:4]] == [
        "hold middle 500 kg soft+low-friction", "hold start 1000 kg low-friction",
        "hold middle 500 kg low-friction", "hold target 0 kg low-friction"]
    assert comp[4].label == "hold middle 500 kg nominal"       # the seals' full friction
    assert {(r.case, r.load_kg, r.variant) for r in comp[5:11]} == {
        ("arc", kg, v) for kg in (0.0, 500.0, 1000.0) for v in ("nominal", "soft")}
    assert [r.case for r in comp[11:]] == ["square", "random-load"]


def test_the_plant_variants_are_their_changes_on_top_and_can_come_from_a_file(
        params, tmp_path, monkeypatch):
    from rnmujoco.experiments import training as T
    hot = params.replace("oil", temperature_c=60.0)         # the run's own parameters stay
    soft = T.variant_params(hot, "soft")
    assert soft.oil.entrained_air_pct == 1.0
    assert (soft.lines.length_ac_m, soft.lines.length_de_m) == (10.0, 10.0)
    assert soft.oil.temperature_c == 60.0 and soft.arm == hot.arm
    assert T.variant_params(hot, "nominal") == hot
    low = T.variant_params(hot, "soft+low-friction")
    for k in T.SEAL_DRY_KEYS:            # the seals' dry friction x 0.3, the viscous part kept
        assert getattr(low.friction, k) == pytest.approx(0.3 * getattr(hot.friction, k))
    assert low.friction.viscous_N_s_m == hot.friction.viscous_N_s_m
    assert low.oil == soft.oil
    # the variant is the shipped preset params/soft-plant.toml
    monkeypatch.setitem(T.PLANT_VARIANTS, "soft-file", "params/soft-plant.toml")
    assert T.variant_params(hot, "soft-file").sections == soft.sections
    monkeypatch.setitem(T.PLANT_VARIANTS, "broken", {"hydraulics": {"no_such_key": 1.0}})
    with pytest.raises(ValueError, match="plant variant 'broken'.*no_such_key"):
        T.variant_params(hot, "broken")


def test_a_training_runs_cost_is_its_terms_on_its_plant_variant(params):
    from rnmujoco.experiments import training as T
    from rnmujoco.experiments.cost import run_terms
    from rnmujoco.simulation.runner import run_scenario
    runs = (T.TrainingRun("arc", 500.0), T.TrainingRun("arc", 500.0, "soft"))
    ctx = U._TuneContext(params, "pid", 0, (T.TrainingPart(("arm",), runs),))
    (nominal, _), (soft, terms) = (U._run_task(ctx, 0, None, r) for r in range(2))
    sp = T.variant_params(params, "soft")
    (sc,) = U.run_scenarios(runs[1], sp, 0).values()
    want = run_terms(run_scenario(sc, "pid", sp, record_terms=False), sc, sp)
    assert terms == want and soft == sum(want.values())
    assert soft != nominal
    assert U.aggregate_cost([nominal, soft], "mean") == (nominal + soft) / 2
    assert U.aggregate_cost([nominal, soft], "worst") == max(nominal, soft)
    assert U.aggregate_cost([nominal, U.DIVERGED], "mean") == U.DIVERGED
    assert U.aggregate_cost([nominal, float("nan")], "worst") == U.DIVERGED


class _ReversedPool:
    """A pool that finishes its tasks last to first (as a real pool may)."""

    workers = 2

    def __init__(self, fn):
        self.fn = fn

    def map(self, args, on_done=None):
        out = [self.fn(*a) for a in args]
        for i in reversed(range(len(args))):
            if on_done is not None:
                on_done(i)
        return out


def test_candidates_are_reduced_in_the_sets_order_whatever_order_tasks_finish(params):
    from rnmujoco.experiments import training as T
    runs = tuple(T.TrainingRun("arc", kg) for kg in (0.0, 500.0, 1000.0))
    ctx = U._TuneContext(params, "pid", 0, (T.TrainingPart(("arm",), runs),))
    seen = []

    def fake(kind, part, values, r, plant=None):
        return (values["kp"] * 10 + r, {}) if kind == "run" else None
    ev = U._Evaluator(_ReversedPool(fake), ctx, 0, {}, "worst", False, 0.0, [],
                      seen.append, U._Stats())
    ev._violation = lambda c: 0.0
    out = ev.evaluate([{"kp": 1.0}, {"kp": 2.0}])
    assert [c.cost for c in out] == [12.0, 22.0]
    assert out[0].run_costs == [10.0, 11.0, 12.0]
    assert seen == [2]                       # the candidates finished, counted


def _same(a, b):
    return (a.values, a.best_cost, a.start_cost, a.restart_costs, a.run_costs,
            a.evaluations) == (b.values, b.best_cost, b.start_cost, b.restart_costs,
                               b.run_costs, b.evaluations)


def test_worker_processes_give_the_serial_result(serial_restarts, params):
    # two restarts side by side on two processes: every (candidate, run) a task
    par = tune(params, "pid", budget=10, case="square", seed=5, workers=2, restarts=2)
    assert _same(par, serial_restarts)


def test_the_surrogate_on_worker_processes_gives_the_serial_result(params):
    kw = dict(budget=10, case="square", seed=5, restarts=2, optimizer="lq-cma")
    assert _same(tune(params, "pid", workers=2, **kw), tune(params, "pid", workers=1, **kw))


def test_a_dask_cluster_gives_the_serial_result(params, monkeypatch):
    from dask.distributed import LocalCluster

    from rnmujoco.experiments import training, tuning
    from rnmujoco.experiments.task_pool import PINNED_ENV
    # Dask's workers run the whole training runs: so does the serial reference here
    monkeypatch.setattr(tuning, "run_scenarios", training.run_scenarios)
    serial = tune(params, "pid", budget=10, case="square", seed=5, workers=1)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, env=dict(PINNED_ENV)) as cluster:
        dask = tune(params, "pid", budget=10, case="square", seed=5,
                    scheduler=cluster.scheduler_address)
    assert _same(dask, serial)


def test_the_worst_aggregate_is_stated_in_the_tuned_file(params):
    r = tune(params, "pid", budget=10, case="square", seed=1, aggregate="worst")
    text = params_to_toml(r)
    assert "--aggregate worst" in text and "worst over the training runs" in text
    assert r.run_costs == [r.best_cost]           # one run: the worst is that run


def test_evaluate_prints_the_cost_per_run_and_term(capsys):
    from rnmujoco.cli import main
    assert main(["tune", "--controller", "pid", "--case", "square", "--evaluate",
                 "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "training cost J" in out and "square nominal" in out
    head = [line for line in out.splitlines() if line.strip().startswith("run ")][0]
    for term in ("iae", "effort", "saturation", "rate", "oscillation", "slow", "hold",
                 "total"):
        assert term in head
    assert "pre-check bench nominal: Ms" in out
    j = float(out.split("training cost J")[1].split(")")[1].split()[0])
    assert math.isfinite(j)
