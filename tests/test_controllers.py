"""Controllers (issue 4): TD and fhan, the ESO, the fuzzy surfaces against scikit-fuzzy, signs,
closed loop on the bench, reset."""

import math

import numpy as np
import pytest

from rnmujoco import fuzzy
from rnmujoco.controllers import CONTROLLERS, make_controller
from rnmujoco.controllers.adrc import (ExtendedStateObserver, TrackingDifferentiator, eso_gains,
                                       fhan)
from rnmujoco.errors import ParameterError
from rnmujoco.plant import BenchPlant
from rnmujoco.simulation import simulate


# --- tracking differentiator ----------------------------------------------------------------
@pytest.mark.parametrize("r0, h", [(3.0, 1e-3), (10.0, 1e-3), (37.0, 5e-4), (500.0, 1e-3)])
@pytest.mark.parametrize("step", [1.0, -1.0])
def test_td_reaches_a_step_in_the_time_optimal_time_without_overshoot(r0, h, step):
    td = TrackingDifferentiator(r0, h)
    td.reset(0.0, 0.0)
    v = np.array([td(step, h)[0] for _ in range(int(3.0 / h))]) * step
    k = np.flatnonzero(v >= 1 - 1e-6)[0]
    t_reach = (k + 1) * h
    assert abs(t_reach - 2 * math.sqrt(1.0 / r0)) <= h      # bang-bang: T = 2 sqrt(|step|/r0)
    assert v.max() - 1 <= r0 * h * h / 2                     # no overshoot beyond one step's term
    assert np.all(np.diff(v[: k]) >= 0)                      # monotonic approach


def test_fhan_is_odd_and_negative_feedback():
    for x1, x2 in [(0.3, 0.0), (0.0, 0.5), (1e-7, 0.0), (2.0, -1.0)]:
        assert fhan(x1, x2, 10.0, 0.01) == pytest.approx(-fhan(-x1, -x2, 10.0, 0.01))
    assert fhan(1.0, 0.0, 10.0, 0.01) < 0 < fhan(-1.0, 0.0, 10.0, 0.01)


def test_td_derivative_follows_a_smooth_sine():
    h, r0, w = 1e-3, 2000.0, 2 * math.pi * 0.5
    td = TrackingDifferentiator(r0, h)
    t = np.arange(0, 6, h)
    td.reset(0.0, w)
    out = np.array([td(math.sin(w * tk), h) for tk in t])
    late = t > 1.0
    # v2 vs the true derivative w cos(w t): within 2 % of its amplitude (the TD lags ~ one step)
    assert np.max(np.abs(out[late, 1] - w * np.cos(w * t[late]))) < 0.02 * w


def test_td_derivative_of_a_noisy_signal_is_smoother_than_finite_difference():
    h = 1e-3
    rng = np.random.default_rng(3)
    t = np.arange(0, 4, h)
    x = np.sin(2 * math.pi * 0.5 * t) + rng.normal(0, 1e-3, t.size)
    td = TrackingDifferentiator(200.0, 10 * h)  # filter factor h0 > h removes noise (paper §2.6)
    v2 = np.array([td(xk, h)[1] for xk in x])
    fd = np.diff(x) / h
    assert np.std(np.diff(v2[1000:])) < 0.05 * np.std(np.diff(fd[1000:]))


# --- extended state observer ---------------------------------------------------------------
def test_eso_gains_are_the_coefficients_of_s_plus_w_to_the_fourth():
    w = 37.0
    assert np.allclose(eso_gains(w), np.poly([-w] * 4)[1:])


def test_eso_recovers_states_and_constant_disturbance_of_a_third_order_plant():
    b0, d, h, w0 = 50.0, -7.0, 1e-3, 150.0
    eso = ExtendedStateObserver(w0, b0)
    x = np.array([0.2, 0.0, 0.0])
    eso.reset(x[0])
    for k in range(4000):
        u = 0.3 * math.sin(2 * math.pi * 0.7 * k * h)
        eso(x[0], u, h)
        for _ in range(20):  # the true plant x''' = b0 u + d, finely integrated
            x = x + (h / 20) * np.array([x[1], x[2], b0 * u + d])
    assert eso.z1 == pytest.approx(x[0], abs=1e-6)
    assert eso.z2 == pytest.approx(x[1], abs=1e-3 * max(1, abs(x[1])))
    assert eso.z3 == pytest.approx(x[2], abs=2e-2 * max(1, abs(x[2])))
    assert eso.z4 == pytest.approx(d, rel=0.02)


def test_eso_refuses_an_unstable_bandwidth():
    with pytest.raises(ParameterError, match="h\\*omega_o"):
        ExtendedStateObserver(2000.0, 10.0).check_step(1e-3)


# --- fuzzy surfaces vs scikit-fuzzy ----------------------------------------------------------
def _corners(n):
    return np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])[:, :n]


def test_tf_surface_matches_scikit_fuzzy_within_one_percent():
    rng = np.random.default_rng(11)
    pts = np.vstack([_corners(3), rng.uniform(0, 1, (3000, 3)),
                     rng.uniform(-0.5, 1.5, (200, 3))])  # and outside: clipped like skfuzzy
    ref = fuzzy.reference_compute(fuzzy.tf_adrc_system(), e=pts[:, 0], r=pts[:, 1], a=pts[:, 2])["o"]
    surf = fuzzy.tf_adrc_surface()
    got = np.array([surf(*p) for p in pts])
    lo, hi = fuzzy.tf_output_range()
    assert np.max(np.abs(got - ref)) < 0.01 * (hi - lo)


def test_fuzzy_pid_surfaces_match_scikit_fuzzy_within_one_percent():
    rng = np.random.default_rng(12)
    pts = np.vstack([np.array([[a, b] for a in (-3, 3) for b in (-3, 3)]),
                     rng.uniform(-3, 3, (3000, 2))])
    ref = fuzzy.reference_compute(fuzzy.fuzzy_pid_system(), e=pts[:, 0], ec=pts[:, 1])
    surf = fuzzy.fuzzy_pid_surfaces()
    got = np.array([surf(*p) for p in pts])
    for k, name in enumerate(("dkp", "dki", "dkd")):
        assert np.max(np.abs(got[:, k] - ref[name])) < 0.01 * 6.0  # output range [-3, 3]


def test_rule_table_file_matches_the_papers_worked_examples():
    rules = {(e, r, a): o for e, r, a, o in fuzzy.tf_adrc_rules()}
    assert rules[("S", "S", "S")] == "VS"
    assert rules[("M", "M", "L")] == "L"
    assert len(rules) == 27
    # and the compiled system fires them: single-rule points give that set's centroid
    surf = fuzzy.tf_adrc_surface()
    assert surf(0.0, 0.0, 0.0) == pytest.approx(1 / 12, abs=2e-3)   # VS alone
    assert surf(0.5, 0.5, 1.0) == pytest.approx(0.75, abs=2e-3)     # L alone
    assert surf(1.0, 1.0, 1.0) == pytest.approx(11 / 12, abs=2e-3)  # VL alone


@pytest.mark.parametrize("e, r, a", [(e, r, a) for e in "SML" for r in "SML" for a in "SML"])
def test_every_tf_rule_fires_alone_at_its_set_peaks(e, r, a):
    peak = {"S": 0.0, "M": 0.5, "L": 1.0}
    centroid = {"VS": 1 / 12, "S": 0.25, "M": 0.5, "L": 0.75, "VL": 11 / 12}
    rules = {(x, y, z): o for x, y, z, o in fuzzy.tf_adrc_rules()}
    ref = fuzzy.reference_compute(fuzzy.tf_adrc_system(), e=peak[e], r=peak[r], a=peak[a])["o"]
    assert ref == pytest.approx(centroid[rules[(e, r, a)]], abs=2e-3)


def test_fuzzy_pid_tables_fire_rule_by_rule():
    peak = {n: float(c) for n, c in zip(("NB", "NM", "NS", "ZO", "PS", "PM", "PB"), range(-3, 4))}
    surf = fuzzy.fuzzy_pid_surfaces()
    sysref = fuzzy.fuzzy_pid_system()
    for e, ec, kp, ki, kd in fuzzy.fuzzy_pid_rules()[::6]:
        out = fuzzy.reference_compute(sysref, e=peak[e], ec=peak[ec])
        got = surf(peak[e], peak[ec])
        for k, (name, want) in enumerate((("dkp", kp), ("dki", ki), ("dkd", kd))):
            # a lone firing set: its centroid (shoulder sets at the ends are asymmetric)
            assert out[name] == pytest.approx(got[k], abs=0.06)
            assert np.sign(out[name]) == np.sign(peak[want]) or peak[want] == 0


# --- every controller ------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("direction", [+1, -1])
def test_sign_drives_rod_toward_reference(params, name, direction):
    c = make_controller(name, params)
    c.reset(0.15)
    u = [c(0.15 + direction * 0.02, 0.15, 1e-3) for _ in range(5)]
    assert all(np.sign(v) == direction for v in u)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_same_return_type_and_terms(params, name):
    c = make_controller(name, params)
    c.reset(0.1)
    u = c(0.12, 0.1, 1e-3)
    assert type(u) is float
    assert all(isinstance(v, float) for v in c.terms.values())
    with pytest.raises(ParameterError):
        c(0.12, 0.1, 0.0)


def test_internal_terms_are_exposed(params):
    assert {"p", "i", "d"} <= set(make_controller("pid", params).terms)
    assert {"dkp", "dki", "dkd"} <= set(make_controller("fuzzy-pid", params).terms)
    assert {"v1", "v2", "v3", "z1", "z2", "z3", "z4"} <= set(make_controller("adrc", params).terms)
    assert {"du", "fuzzy_o"} <= set(make_controller("tf-adrc", params).terms)


def test_pid_output_is_saturated_and_integrator_does_not_wind_up(params):
    c = make_controller("pid", params.replace("controllers.pid", ki=5.0, kd=0.0))
    c.reset(0.0)
    for _ in range(5000):
        u = c(0.2, 0.0, 1e-3)          # a large error the output cannot remove
    assert u == pytest.approx(c.u_max)
    assert abs(c.i_term) < 1e-6         # no integration while saturated in the error's direction
    u = c(0.0, 0.0, 1e-3)
    assert abs(u) < 1e-6                # so the output drops at once when the error vanishes


def _bench_step(params, name, cylinder="AC", seconds=8.0):
    plant = BenchPlant(params, cylinder)
    s = plant.stroke_m(cylinder)
    plant.reset(0.1 * s)
    n = int(seconds / 1e-3)
    ref = np.full(n, 0.5 * s)
    ctrl = make_controller(name, params)
    return simulate(plant, {cylinder: ctrl}, {cylinder: ref}, {cylinder: np.zeros(n)}, 1e-3), ctrl


# Bands (README "Controllers") each tuned controller holds a 0.4-stroke step within, 6-8 s
# after it, on the bench: 0.5 mm for the PID family and TF-ADRC (whose tuned wc = 1.1 rad/s
# leaves a slow 0.4 mm peak-to-peak drift), 0.1 mm for ADRC; measured: PID 0.21 mm, fuzzy PID
# 0.21, ADRC 0.002, TF-ADRC 0.19.
HOLD_BAND_MM = {"pid": 0.5, "fuzzy-pid": 0.5, "adrc": 0.1, "tf-adrc": 0.5}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_closed_loop_bench_step_is_reached_and_held(params, name):
    rec, _ = _bench_step(params, name)
    d = rec.data["AC"]
    err = (d["ref_m"] - d["pos_m"])[6000:] * 1e3
    assert np.max(np.abs(err)) < HOLD_BAND_MM[name]
    assert np.ptp(err) < 2 * HOLD_BAND_MM[name]  # and it is held still, not oscillating


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_reset_makes_a_second_run_identical(params, name):
    rec1, ctrl = _bench_step(params, name, seconds=2.0)
    plant = BenchPlant(params, "AC")
    plant.reset(0.1 * plant.stroke_m("AC"))
    n = len(rec1.t_s)
    rec2 = simulate(plant, {"AC": ctrl}, {"AC": rec1.data["AC"]["ref_m"]}, {"AC": np.zeros(n)}, 1e-3)
    for q in ("pos_m", "u_V", "p1_Pa"):
        assert np.array_equal(rec1.data["AC"][q], rec2.data["AC"][q])


@pytest.mark.parametrize("name", ["adrc", "tf-adrc"])
def test_start_limiter_reduces_the_arc_start_jump(params, name):
    """The paper's Fig. 22 fix: the output limit ramps in over 1 s (the ESO sees the limited u),
    plus a 20 ms output filter; the jump of u at the start of the arc becomes smaller."""
    from rnmujoco.metrics import tracking_metrics
    from rnmujoco.runner import make_loop
    from rnmujoco.scenarios import make_scenario
    sc = make_scenario("arc", None, 1e-3, 0, params.arm.clamp_head_load_kg)
    jumps = []
    for p in (params, params.replace(f"controllers.{name}", start_ramp_s=1.0,
                                     output_filter_s=0.02)):
        loop = make_loop(sc, name, p)
        for _ in range(2000):
            loop.step()
        rec = loop.recording()
        peaks = [tracking_metrics(rec.t_s, rec.data[c]["pos_m"], rec.data[c]["ref_m"],
                                  u=rec.data[c]["u_V"])["start_du_peak_V"] for c in ("AC", "DE")]
        jumps.append(max(peaks))
        # while ramping, |u| stays under the ramped limit
        t = rec.t_s[:1000] + 1e-3
        if p is not params:
            for c in ("AC", "DE"):
                assert np.all(np.abs(rec.data[c]["u_V"][:1000]) <= 333.333 * t + 1e-9)
    assert jumps[1] < jumps[0]
