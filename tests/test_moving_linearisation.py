"""Frozen-time linearisation while the rods move (linearize(moving=True), margins --moving)
and identification while moving (analysis.moving_response): the operating point is the one
the closed loop passes through, the lands' pressure drops add damping, at a pose where the
plan rests the moving model is the held one, the head swings on its sliding pin, and the
loops identified in simulation have the frozen-time model's Ms."""

import numpy as np
import pytest

from rnmujoco.analysis.linearize import linearize


def test_the_moving_operating_point_is_the_commands_the_simulated_arc_needs(params):
    """At 5 s on the arc with 1000 kg the moving equilibrium's valve commands (from the plan's
    speed and MuJoCo's inverse dynamics alone) agree with what the PID commands at that
    instant of the simulated arc, within 3 % (the PID's tracking error and its dynamics are
    the difference); the rods' speeds are the plan's."""
    from rnmujoco.experiments.cases import case_scenarios
    from rnmujoco.simulation.runner import run_scenario
    model = linearize(5.0, 1000.0, params, moving=True)
    assert model.info["moving"] and model.info["dry_friction"]
    (sc,) = case_scenarios("arc", params, 0, 1000.0).values()
    rec = run_scenario(sc, "pid", params)
    i = int(np.searchsorted(rec.t_s, 5.0))
    sim = np.array([rec.data[c]["u_V"][i] for c in ("AC", "DE")])
    assert model.u0_V == pytest.approx(sim, rel=0.03)
    assert min(abs(v) for v in model.info["rod_velocity_m_s"]) > 5e-3     # both rods slide


def test_moving_adds_the_lands_damping_and_at_rest_is_the_hold(params):
    """The first hydraulic mode while moving at mid-arc (500 kg) is better damped than held
    (the lands' flow-pressure coefficient at their actual pressure drops is far above the
    null's); at the arc's start the plan is at rest and the moving model is the held one."""
    held = linearize(5.0, 500.0, params)
    moving = linearize(5.0, 500.0, params, moving=True)
    hyd = lambda m: [z for w, z in m.modes() if w > 20.0][0]        # noqa: E731 (not the head)
    assert hyd(moving) > 1.5 * hyd(held)
    rest_moving = linearize("start", 500.0, params, moving=True)
    rest_held = linearize("start", 500.0, params)
    assert np.allclose(rest_moving.A, rest_held.A, rtol=1e-9, atol=1e-12)
    assert rest_moving.info["rod_velocity_m_s"] == [0.0, 0.0]


def test_the_clamp_head_swings_almost_undamped_while_its_pin_slides(params):
    """Held, the head pin's bearing friction holds the clamp head (no slow oscillatory mode);
    moving, the pin slides, its friction is a constant torque, and the head's pendulum swing
    (about 0.65 Hz: g / w^2 puts its centre of gravity about 0.6 m below the pin) keeps zeta below 0.01: the mode the moving margins
    of the ADRC pair peak at."""
    held = linearize(5.0, 500.0, params)
    moving = linearize(5.0, 500.0, params, moving=True)
    assert not [w for w, z in held.modes() if w < 2 * np.pi * 2.0]
    swing = [(w, z) for w, z in moving.modes() if w < 2 * np.pi * 2.0]
    assert len(swing) == 1
    w, z = swing[0]
    assert 2 * np.pi * 0.5 < w < 2 * np.pi * 0.8 and 0.0 < z < 0.01


def test_the_loop_identified_while_moving_agrees_with_the_frozen_time_model(params):
    """The PID's loops identified in simulation over a 3 s window centred on 5 s of the arc
    (500 kg; two runs differenced, the head swing's lines left quiet) have the Ms the frozen-
    time linear model gives on the same lines, within 6 %; the swing's lines are the ones
    left out; every line's estimate is finite."""
    from rnmujoco.analysis.linear_loops import analyse
    from rnmujoco.analysis.moving_response import (
        linear_on_lines,
        measure_moving_loop,
        ms_on_lines,
    )
    out = measure_moving_loop("pid", 5.0, 500.0, params)
    (lin,) = analyse("pid", params, "arm", [(5.0, 500.0, "moving")], keep_response=True)
    for c, r in out.items():
        assert r.info["method"] == "moving" and np.all(np.isfinite(r.L))
        assert any(0.5 < f < 0.8 for f in r.info["guarded_modes_hz"])
        assert not np.any(np.abs(r.freq_hz - 0.64) < 0.1)
        assert ms_on_lines(r.L) == pytest.approx(
            ms_on_lines(linear_on_lines(lin, c, r.freq_hz)), rel=0.06)
        assert 10.0 < r.info["rod_speed_mm_s"] < 40.0


def test_margins_moving_writes_the_held_moving_and_identified_columns(tmp_path):
    """``margins --moving`` writes moving.csv with every column of MOVING_COLUMNS filled
    for a pose where the rods move, and its report section; at the arc's start no window
    fits (the plan at rest): the linear columns are filled, the identified ones empty and its
    status says why."""
    import csv

    from rnmujoco.cli import main
    from rnmujoco.experiments.margins import MOVING_COLUMNS
    out = tmp_path / "m"
    assert main(["margins", "--controllers", "pid", "--poses", "start,5", "--load-kg", "500",
                 "--moving", "--no-plots", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "moving.csv")))
    assert [(r["pose"], r["cylinder"]) for r in rows] == [("start", "AC"), ("start", "DE"),
                                                          ("t=5s", "AC"), ("t=5s", "DE")]
    assert tuple(rows[0]) == MOVING_COLUMNS
    for r in rows[:2]:
        assert r["status_moving"] == "no window" and r["ms_moving_identified"] == ""
        assert r["ms_moving"] != ""
    for r in rows[2:]:
        assert all(r[k] != "" for k in MOVING_COLUMNS)
        assert float(r["ms_moving_identified"]) == pytest.approx(
            float(r["ms_moving_linear_on_lines"]), rel=0.06)
    assert "Ms moving identified" in (out / "report.md").read_text()


def test_the_moving_point_is_found_where_the_coarse_continuation_stalls(params):
    """On the soft plant at 2.5 s with 1000 kg the four-step continuation in the speed stalls
    (a step crosses the valve's underlap edge); the twenty-step one finds the point, whose
    commands are the nominal plant's within 1 % (the soft plant's compliance hardly changes
    the steady flows)."""
    import rnmujoco.simulation.equilibrium as eq
    from rnmujoco.experiments.training import variant_params
    with pytest.MonkeyPatch.context() as mp, pytest.raises(RuntimeError, match="no moving"):
        mp.setattr(eq, "MOVING_CONTINUATION_FINE", eq.MOVING_CONTINUATION)   # no retry
        linearize(2.5, 1000.0, variant_params(params, "soft"), moving=True)
    soft = linearize(2.5, 1000.0, variant_params(params, "soft"), moving=True)
    nominal = linearize(2.5, 1000.0, params, moving=True)
    assert soft.u0_V == pytest.approx(nominal.u0_V, rel=0.01)


def test_a_moving_points_model_is_cached_with_its_friction(params):
    """The held models of plants that differ only in the seals' dry friction are one (the
    held model has none); the moving ones are not (the rods slide against it)."""
    from rnmujoco.analysis.linear_loops import plant_point
    low = params.replace("friction", coulomb_N=0.3 * params.friction.coulomb_N,
                         breakaway_N=0.3 * params.friction.breakaway_N)
    assert plant_point(params, "arm", (5.0, 500.0)) is plant_point(low, "arm", (5.0, 500.0))
    a = plant_point(params, "arm", (5.0, 500.0, "moving"))
    b = plant_point(low, "arm", (5.0, 500.0, "moving"))
    assert a is not b and not np.allclose(a.u0_V, b.u0_V, rtol=1e-6)
