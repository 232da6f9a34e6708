"""Tuning: reproducible for a seed, never worse than the start on its training cost."""

import tomllib

import pytest

from rnmujoco.experiments.tuning import cost, params_to_toml, tune
from rnmujoco.params import load_params


@pytest.fixture(scope="module")
def results(params):
    return [tune(params, "pid", budget=12, case="square", seed=3) for _ in range(2)]


def test_tuning_is_reproducible_for_a_seed(results):
    a, b = results
    assert a.values == b.values and a.best_cost == b.best_cost


def test_tuned_is_never_worse_than_start(results, params):
    r = results[0]
    assert r.best_cost <= r.start_cost
    assert r.start_cost == pytest.approx(cost(params, "pid", "square"))
    assert cost(r.params, "pid", "square") == pytest.approx(r.best_cost)
    assert r.evaluations == 12          # exactly the budget


def test_tuned_toml_round_trips_through_params(results, tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(params_to_toml(results[0]))
    p = load_params(f)
    # trained on a bench case: the bench sub-table holds the result, the arm keeps its values
    assert p.controller("pid", "bench").kp == pytest.approx(results[0].values["kp"])
    assert p.controller("pid", "arm") == load_params().controller("pid", "arm")
    assert "rnmujoco" in f.read_text().splitlines()[0]
    assert tomllib.loads(f.read_text())["controllers"]["pid"]["bench"]["ki"] == pytest.approx(
        results[0].values["ki"])


def test_each_training_case_tunes_its_own_plant(params):
    from rnmujoco.experiments.tuning import training_plants, with_values
    assert training_plants("arc") == ("arm",)
    assert training_plants("arc-loads") == ("arm",)
    assert training_plants("square") == ("bench",)
    assert training_plants("square+arc") == ("arm", "bench")
    arm = with_values(params, "pid", "arc", {"kp": 7.0})
    assert arm.controller("pid", "arm").kp == 7.0
    assert arm.controller("pid", "bench").kp == params.controller("pid", "bench").kp
    both = with_values(params, "pid", "square+arc", {"kp": 7.0})
    assert both.controller("pid", "arm").kp == both.controller("pid", "bench").kp == 7.0


def test_tuned_observer_bandwidths_stay_below_the_arms_first_hydraulic_mode(params):
    from rnmujoco.analysis import verification as V
    from rnmujoco.experiments.tuning import OMEGA_O_MAX_RAD_S, search_space
    first_mode = min(min(w[1] for w in V.arm_modes_on_arc(params, load).values())
                     for load in (0.0, 500.0, 1000.0))
    assert OMEGA_O_MAX_RAD_S["arm"] < first_mode
    for name in ("adrc", "tf-adrc"):
        assert search_space(name, "arm")["omega_o_rad_s"][1] == OMEGA_O_MAX_RAD_S["arm"]
        assert params.controller(name, "arm").omega_o_rad_s <= OMEGA_O_MAX_RAD_S["arm"]


@pytest.mark.parametrize("budget", [10, 12, 37, 300, 301])
def test_every_controller_gets_exactly_the_budget(budget):
    from rnmujoco.experiments.tuning import population_for
    pop = population_for(budget)
    assert pop >= 5 and budget % pop == 0 and budget // pop >= 1


def test_equal_evaluations_for_different_dimensions(params):
    from rnmujoco.experiments.tuning import tune as tune_
    # 3-dim PID and 8-dim fuzzy PID get the same count (one population size for all)
    assert tune_(params, "pid", budget=10, case="square").evaluations == 10
    assert tune_(params, "fuzzy-pid", budget=10, case="square").evaluations == 10


def test_restarts_keep_the_best_of_independent_seeded_runs(params):
    one = [tune(params, "pid", budget=10, case="square", seed=3 + i) for i in range(2)]
    both = tune(params, "pid", budget=10, case="square", seed=3, restarts=2)
    assert both.restart_costs == [r.best_cost for r in one]
    assert both.best_cost == min(r.best_cost for r in one)
    assert both.evaluations == 20
    assert "--restarts 2" in params_to_toml(both)
