"""The defaults on the default arc (500 kg, 40 degC): no chamber reaches the return line's
pressure (the anti-cavitation valves never open), DE stays out of the valve limit, no controller
rings, none has a slow mode, and no TF-ADRC input sits in one fuzzy set."""

import numpy as np
import pytest

from rnmujoco.analysis.metrics import recording_metrics
from rnmujoco.control.controllers import CONTROLLERS
from rnmujoco.simulation.runner import run_scenario
from rnmujoco.simulation.scenarios import make_scenario


@pytest.fixture(scope="module")
def arc_runs(params):
    sc = make_scenario("arc", None, params.simulation.control_period_s, 0,
                       params.arm.clamp_head_load_kg)
    return sc, {name: run_scenario(sc, name, params) for name in CONTROLLERS}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_no_chamber_reaches_the_return_pressure_on_the_default_arc(params, arc_runs, name):
    _, runs = arc_runs
    rec = runs[name]
    assert rec.complete
    pt = params.hydraulics.tank_pressure_Pa
    for c in rec.cylinders:
        low = min(rec.data[c]["p1_Pa"].min(), rec.data[c]["p2_Pa"].min())
        assert low > pt + 0.1e6, (c, low)         # 0.1 MPa above the anti-cavitation feed


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_de_stays_out_of_the_valve_limit_98_percent_of_the_arc(arc_runs, name):
    sc, runs = arc_runs
    rows = {r["cylinder"]: r for r in recording_metrics(runs[name], sc)}
    assert rows["DE"]["u_sat_pct"] <= 2.0


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_no_controller_rings_on_the_default_arc(arc_runs, name):
    sc, runs = arc_runs
    for r in recording_metrics(runs[name], sc):
        assert r["osc_vel_rms_mm_s"] <= 2.0, r["cylinder"]


def test_tf_adrc_inputs_are_never_pinned_and_the_schedule_acts_on_the_arc(params, arc_runs):
    """No scaled input is pinned at L (median below 0.75, L strongest less than half of the
    time: the fuzzy module is not a fixed gain boost), and on both cylinders the error input
    reaches beyond S at its peaks (99th percentile >= 0.25): the schedule acts. With the shipped
    tuning (DE at 360) the error input spans S, M and L on both cylinders (99th percentile 0.83
    AC, 1.05 DE) while the rate inputs stay in S (0.12-0.18): the schedule acts on the error
    alone (docs/results.md)."""
    from rnmujoco.control.fuzzy import set_occupancy
    _, runs = arc_runs
    rec = runs["tf-adrc"]
    c = params.controller("tf-adrc")
    for cyl in rec.cylinders:
        t = rec.terms[cyl]
        for x, g in ((t["e1"], c.ge_per_V), (t["e2"], c.gr_s_per_V), (t["e3"], c.ga_s2_per_V)):
            scaled = np.abs(x) * g
            occ = set_occupancy(scaled)
            assert np.median(scaled) < 0.75 and occ["L"] < 0.5, (cyl, occ)
        assert np.percentile(np.abs(t["e1"]) * c.ge_per_V, 99) >= 0.25, cyl


# the 0.1-1 Hz error every built-in must stay under on the arc: the whole-error target
# for the ADRC (0.35 mm RMS); the published ADRC's slow mode puts 7.5 / 10.4 mm there
SLOW_ERROR_LIMIT_MM = 0.35


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_no_controller_has_a_slow_mode_on_the_default_arc(arc_runs, name):
    sc, runs = arc_runs
    for r in recording_metrics(runs[name], sc):
        assert r["slow_error_rms_mm"] <= SLOW_ERROR_LIMIT_MM, r["cylinder"]


def test_the_slow_mode_metric_sees_the_published_adrcs_swing(params):
    """The published ADRC (params/as-published.toml) on the same arc: its 2 rad/s swing after
    the turnaround is over 10x the limit and most of its error (the oscillation metric, above
    1 Hz, read 1.4 / 2.0 mm/s for it: within the limit it was tuned to)."""
    from pathlib import Path

    from rnmujoco.params import load_params
    published = load_params(Path(__file__).resolve().parents[1] / "params" / "as-published.toml")
    sc = make_scenario("arc", None, params.simulation.control_period_s, 0,
                       params.arm.clamp_head_load_kg)
    rows = recording_metrics(run_scenario(sc, "adrc", published, record_terms=False), sc)
    for r in rows:
        assert r["slow_error_rms_mm"] > 10 * SLOW_ERROR_LIMIT_MM, r["cylinder"]
        assert r["slow_error_rms_mm"] > 0.8 * r["rms_error_mm"], r["cylinder"]
