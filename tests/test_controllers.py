"""Controllers: TD and fhan, the ESO, the exact fuzzy inference against scikit-fuzzy, signs,
closed loop on the bench, reset."""

import math

import numpy as np
import pytest

from rnmujoco.control import fuzzy
from rnmujoco.control.controllers import CONTROLLERS, make_controller
from rnmujoco.control.controllers.adrc import ExtendedStateObserver, eso_gains
from rnmujoco.control.controllers.layout import A_E1, A_V1, A_V2, A_Z1, C_BNOM, C_L1, C_WC
from rnmujoco.control.controllers.tracking_differentiator import TrackingDifferentiator, fhan
from rnmujoco.errors import ParameterError
from rnmujoco.physics.plant import BenchPlant
from rnmujoco.simulation.loop import simulate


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


# --- compiled (exact) fuzzy inference vs scikit-fuzzy -----------------------------------------
# The kernels integrate the piecewise-linear aggregate exactly; scikit-fuzzy samples it on its
# universe plus the clip points, so the two differ only by skfuzzy's sampling (~3e-5 of the
# output range here).
def _corners(n):
    return np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])[:, :n]


def test_tf_inference_matches_scikit_fuzzy_to_its_sampling_error():
    rng = np.random.default_rng(11)
    pts = np.vstack([_corners(3), rng.uniform(0, 1, (3000, 3)),
                     rng.uniform(-0.5, 1.5, (200, 3))])  # and outside: clipped like skfuzzy
    ref = fuzzy.reference_compute(fuzzy.tf_adrc_system(), e=pts[:, 0], r=pts[:, 1], a=pts[:, 2])["o"]
    surf = fuzzy.tf_adrc_system_compiled()
    got = np.array([surf(*p) for p in pts])
    lo, hi = fuzzy.tf_output_range()
    assert np.max(np.abs(got - ref)) < 2e-4 * (hi - lo)


def test_fuzzy_pid_inference_matches_scikit_fuzzy_to_its_sampling_error():
    rng = np.random.default_rng(12)
    pts = np.vstack([np.array([[a, b] for a in (-3, 3) for b in (-3, 3)]),
                     rng.uniform(-3, 3, (1000, 2))])
    ref = fuzzy.reference_compute(fuzzy.fuzzy_pid_system(), e=pts[:, 0], ec=pts[:, 1])
    surf = fuzzy.fuzzy_pid_system_compiled()
    got = np.array([surf(*p) for p in pts])
    for k, name in enumerate(("dkp", "dki", "dkd")):
        assert np.max(np.abs(got[:, k] - ref[name])) < 2e-4 * 6.0  # output range [-3, 3]


@pytest.mark.parametrize("which", ["tf", "pid"])
def test_chain_centroid_equals_the_general_construction(which):
    """The output sets form a chain (only neighbours overlap), so the fast path integrates each
    interval between two peaks alone; it gives the general construction's centroid (every
    piece, every crossing, sorted) to round-off, for random clip levels with zeros among them."""
    from rnmujoco.control.fuzzy import (centroid_work_size, is_chain, mamdani_centroid,
                                        PID_SETS, TF_OUTPUT_SETS)
    sets = TF_OUTPUT_SETS if which == "tf" else PID_SETS
    assert is_chain(sets)
    surf = (fuzzy.tf_adrc_system_compiled() if which == "tf" else
            fuzzy.fuzzy_pid_system_compiled()).flat.copy()
    n = int(surf[0])
    start = 1 + n + (9 if which == "tf" else 0)
    k = len(sets)
    work = np.zeros(centroid_work_size(k))
    rng = np.random.default_rng(3)
    for _ in range(3000):
        alpha = rng.uniform(0, 1, k) * (rng.uniform(0, 1, k) < 0.6)
        if not alpha.any():
            alpha[rng.integers(k)] = rng.uniform(0.01, 1)
        fast = mamdani_centroid(surf, n, start, k, alpha, work, True)
        slow = mamdani_centroid(surf, n, start, k, alpha, work, False)
        assert fast == pytest.approx(slow, rel=1e-12, abs=1e-12)
    assert not is_chain({"A": (0.0, 0.0, 0.6), "B": (0.0, 0.5, 1.0), "C": (0.5, 1.0, 1.0)})


def test_rule_table_file_matches_the_papers_worked_examples():
    rules = {(e, r, a): o for e, r, a, o in fuzzy.tf_adrc_rules()}
    assert rules[("S", "S", "S")] == "VS"
    assert rules[("M", "M", "L")] == "L"
    assert len(rules) == 27
    # and the compiled system fires them: single-rule points give that set's centroid
    surf = fuzzy.tf_adrc_system_compiled()
    assert surf(0.0, 0.0, 0.0) == pytest.approx(1 / 12, abs=1e-12)   # VS alone, exactly
    assert surf(0.5, 0.5, 1.0) == pytest.approx(0.75, abs=1e-12)     # L alone
    assert surf(1.0, 1.0, 1.0) == pytest.approx(11 / 12, abs=1e-12)  # VL alone


@pytest.mark.parametrize("e, r, a", [(e, r, a) for e in "SML" for r in "SML" for a in "SML"])
def test_every_tf_rule_fires_alone_at_its_set_peaks(e, r, a):
    peak = {"S": 0.0, "M": 0.5, "L": 1.0}
    centroid = {"VS": 1 / 12, "S": 0.25, "M": 0.5, "L": 0.75, "VL": 11 / 12}
    rules = {(x, y, z): o for x, y, z, o in fuzzy.tf_adrc_rules()}
    ref = fuzzy.reference_compute(fuzzy.tf_adrc_system(), e=peak[e], r=peak[r], a=peak[a])["o"]
    assert ref == pytest.approx(centroid[rules[(e, r, a)]], abs=2e-3)


def test_fuzzy_pid_tables_fire_rule_by_rule():
    peak = {n: float(c) for n, c in zip(("NB", "NM", "NS", "ZO", "PS", "PM", "PB"), range(-3, 4))}
    surf = fuzzy.fuzzy_pid_system_compiled()
    sysref = fuzzy.fuzzy_pid_system()
    for e, ec, kp, ki, kd in fuzzy.fuzzy_pid_rules()[::6]:
        out = fuzzy.reference_compute(sysref, e=peak[e], ec=peak[ec])
        got = surf(peak[e], peak[ec])
        for k, (name, want) in enumerate((("dkp", kp), ("dki", ki), ("dkd", kd))):
            # a lone firing set: its centroid (shoulder sets at the ends are asymmetric)
            assert out[name] == pytest.approx(got[k], abs=1e-3)
            assert np.sign(out[name]) == np.sign(peak[want]) or peak[want] == 0


# --- every controller ------------------------------------------------------------------------
@pytest.mark.parametrize("form", ["engineered", "published"])
@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("direction", [+1, -1])
def test_sign_drives_rod_toward_reference(params, published_params, name, direction, form):
    c = make_controller(name, params if form == "engineered" else published_params)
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
    ctrl = make_controller(name, params, "bench")
    return simulate(plant, {cylinder: ctrl}, {cylinder: ref}, {cylinder: np.zeros(n)}, 1e-3), ctrl


def _arm_step(params, name, step_m=0.02, seconds=20.0, load_kg=500.0):
    """Both rods step by ``step_m`` from the arc's middle pose, held for ``seconds``."""
    from rnmujoco.control.trajectory import plan_arc
    from rnmujoco.physics.plant import ArmPlant
    plan = plan_arc(round_trip=True)
    y0 = {c: float(plan.rod_m(c, np.array([5.0]))[0]) for c in ("AC", "DE")}
    plant = ArmPlant(params, load_kg)
    plant.set_pose_from_rods(y0["AC"], y0["DE"])
    n = int(seconds / 1e-3)
    ctrls = {c: make_controller(name, params, "arm") for c in ("AC", "DE")}
    refs = {c: np.full(n, y0[c] + step_m) for c in ("AC", "DE")}
    return simulate(plant, ctrls, refs, {c: np.zeros(n) for c in ("AC", "DE")}, 1e-3)


# "Settled without sustained oscillation", over the last 2 s of a step: the error stays within
# SETTLE_BAND_MM of the reference and the rod's RMS speed is below STILL_MM_S (a limit cycle of
# the arm's first mode at 1 mm amplitude would be 40 mm/s).
SETTLE_BAND_MM, STILL_MM_S = 0.5, 0.5


# (the previous round's fuzzy PID bench tuning kept moving at 0.85 mm/s RMS after the step;
# the bench part's cost has no term for it, so this test is what checks it)
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_bench_step_settles_without_sustained_oscillation(params, name):
    rec, _ = _bench_step(params, name)
    d = rec.data["AC"]
    last = slice(-2000, None)
    err = (d["ref_m"] - d["pos_m"])[last] * 1e3
    assert np.max(np.abs(err)) < SETTLE_BAND_MM
    assert np.sqrt(np.mean(d["vel_m_s"][last] ** 2)) * 1e3 < STILL_MM_S


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_arm_step_settles_without_sustained_oscillation(params, name):
    """20 s: the ADRC pair overshoots a 20 mm step by about 10 mm and is within 0.5 mm only
    after about 15 s (its observer is kept below the arm's first mode); the PIDs in 2 s."""
    rec = _arm_step(params, name)
    assert rec.complete
    last = slice(-2000, None)
    for c in ("AC", "DE"):
        d = rec.data[c]
        err = (d["ref_m"] - d["pos_m"])[last] * 1e3
        assert np.max(np.abs(err)) < SETTLE_BAND_MM, c
        assert np.sqrt(np.mean(d["vel_m_s"][last] ** 2)) * 1e3 < STILL_MM_S, c


@pytest.mark.parametrize("form", ["engineered", "published"])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_reset_makes_a_second_run_identical(params, published_params, name, form):
    params = params if form == "engineered" else published_params
    rec1, ctrl = _bench_step(params, name, seconds=2.0)
    plant = BenchPlant(params, "AC")
    plant.reset(0.1 * plant.stroke_m("AC"))
    n = len(rec1.t_s)
    rec2 = simulate(plant, {"AC": ctrl}, {"AC": rec1.data["AC"]["ref_m"]}, {"AC": np.zeros(n)}, 1e-3)
    for q in ("pos_m", "u_V", "p1_Pa"):
        assert np.array_equal(rec1.data["AC"][q], rec2.data["AC"][q])


@pytest.mark.parametrize("name", ["adrc", "tf-adrc"])
def test_start_limiter_keeps_u_under_the_ramped_limit(params, name):
    """The paper's Fig. 22 fix: the output limit ramps in over 1 s (the ESO sees the limited u),
    plus a 20 ms output filter. On the physical plant the tuned pair barely jumps at the start
    (0.09 / 0.13 V per period), and with the fix ADRC rings (docs/results.md), so what is
    tested is the mechanism: while ramping, |u| stays under the ramped limit, and the fix
    changes the run."""
    from rnmujoco.analysis.metrics import tracking_metrics
    from rnmujoco.simulation.runner import make_loop
    from rnmujoco.simulation.scenarios import make_scenario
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
    assert jumps[1] != jumps[0]


def test_pid_derivative_acts_on_the_measurement_so_a_reference_step_gives_no_kick(params):
    p = params.replace("controllers.pid", kp=10.0, ki=0.0, kd=0.5)
    c = make_controller("pid", p)
    c.reset(0.1)
    for _ in range(50):
        c(0.1, 0.1, 1e-3)
    u = c(0.11, 0.1, 1e-3)                   # a 10 mm reference step, rod still
    assert u == pytest.approx(10.0 * 200.0 * 0.01, rel=1e-12)   # Kp e alone
    u = c(0.11, 0.101, 1e-3)                 # the rod moves 1 mm: the derivative brakes it
    assert u < 10.0 * 200.0 * 0.009


def test_td_filter_factor_must_exceed_the_control_period(params):
    with pytest.raises(ParameterError, match="td_h0 > control period"):
        params.replace("controllers.adrc", td_h0=params.simulation.control_period_s)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_output_limit_above_the_valve_saturation_is_refused(params, name):
    with pytest.raises(ParameterError, match="current_limit_mA / amplifier_gain_mA_V"):
        params.replace(f"controllers.{name}", output_limit_V=400.0)


def test_output_limit_check_ends_the_cli_with_exit_2(compare_error_line):
    assert "333.333 V" in compare_error_line("[controllers.adrc]\noutput_limit_V = 500.0\n")


@pytest.mark.parametrize("form", ["engineered", "published"])
def test_tf_schedule_compensation_is_continuous_bounded_and_reduces_the_error(params, form):
    """du is the scheduled part of the feedback: k o_n times the position feedback, at most
    k lambda1 |e1| (published) or k omega_c |e1| / b0 (engineered, in V), with e1's sign."""
    # the published form has no pressure feedback: off on both plants, the bench's first
    p = params.replace("controllers.tf-adrc.bench", active_damping_V_per_MPa=0.0).replace(
        "controllers.tf-adrc", form=form, active_damping_V_per_MPa=0.0)
    c = make_controller("tf-adrc", p)
    k = p.controller("tf-adrc").schedule_gain
    gain = c.cp[C_L1] if form == "published" else c.cp[C_WC] / c.cp[C_BNOM]
    for e1 in (-2.0, -0.01, 0.0, 0.01, 2.0):
        c.reset(0.1)
        c.cs[A_V1] = c.cs[A_Z1] + e1       # an observer error e1 [V]
        c(0.1 + e1 / 200.0, 0.1, 1e-3)
        du = c.terms["du"]
        e = c.cs[A_E1]
        assert du * e >= 0                      # pushes toward the reference
        assert abs(du) <= k * gain * abs(e) + 1e-12   # bounded
    assert abs(c.terms["du"]) > 0


def test_tf_paper_relay_variant_stays_reachable(params):
    p = params.replace("controllers.tf-adrc", fuzzy_mode="paper", ku_V=50.0)
    c = make_controller("tf-adrc", p)
    c.reset(0.1)
    c(0.12, 0.1, 1e-3)
    assert c.cp[__import__("rnmujoco.control.controllers.layout", fromlist=["x"]).C_FMODE] == 1.0


ENGINEERED_OPTIONS = [{"gain_model": "load"}, {"feedback_law": "fal"}, {"spool_lag_model": 1},
                      {"td_feedforward": 0}]


@pytest.mark.parametrize("name", ["adrc", "tf-adrc"])
@pytest.mark.parametrize("option", ENGINEERED_OPTIONS, ids=lambda o: "-".join(map(str, *o.items())))
@pytest.mark.parametrize("direction", [+1, -1])
def test_every_engineered_option_drives_the_rod_toward_the_reference(params, name, option,
                                                                    direction):
    from rnmujoco.control.signals import TickSignals
    c = make_controller(name, params.replace(f"controllers.{name}", **option))
    c.reset(0.15)
    sig = TickSignals(0.0, 1e-3, 0.15 + direction * 0.02, 0.0, 0.0, 0.15, 9e6, 6e6)
    u = [c(sig._replace(t_s=k * 1e-3)) for k in range(5)]
    assert all(np.sign(v) == direction for v in u)


@pytest.mark.parametrize("name", ["pid", "fuzzy-pid"])
def test_pid_feedforward_is_the_planned_velocity_through_the_velocity_gain(params, name):
    """On the plan (e = 0) the first command is the feed-forward alone, Kf r_dot / Kv: one Kv
    ("nominal"), or the load model's gain in the direction of motion ("load"), so the same
    speed takes a different command extending and retracting under a load."""
    from rnmujoco.control.design import nominal_velocity_gain_per_V, velocity_gain_at_load_per_V
    from rnmujoco.control.signals import TickSignals
    h = params.hydraulics
    p1, p2 = 9e6, 6e6
    force = p1 * h.area_cap_m2 - p2 * h.area_rod_m2
    for model in ("nominal", "load"):
        p = params.replace(f"controllers.{name}", gain_model=model)
        for v in (0.05, -0.05):
            c = make_controller(name, p)
            c.reset(0.2)
            u = c(TickSignals(0.0, 1e-3, 0.2, v, 0.0, 0.2, p1, p2))
            kv = p.controller(name).kv_scale * (
                nominal_velocity_gain_per_V(h) if model == "nominal"
                else velocity_gain_at_load_per_V(h, v, force))
            assert u == pytest.approx(h.transducer_gain_V_m * v / kv, rel=1e-12)
    off = make_controller(name, params.replace(f"controllers.{name}", velocity_feedforward=0))
    off.reset(0.2)
    assert off(TickSignals(0.0, 1e-3, 0.2, 0.05, 0.0, 0.2, p1, p2)) == 0.0


def test_engineered_adrc_on_the_plan_commands_the_feedforward(params):
    """With the observer at rest on the plan, the law's first command is v2 / b0 (the TD on the
    planner's derivatives: v2 = r_dot + h r_ddot after its step), nothing from the feedback."""
    from rnmujoco.control.design import nominal_velocity_gain_per_V
    from rnmujoco.control.signals import TickSignals
    h = params.hydraulics
    # one b0 (the load model's by direction is tested with it), no pressure feedback
    params = params.replace("controllers.adrc", gain_model="nominal", active_damping_V_per_MPa=0.0)
    c = make_controller("adrc", params)
    c.reset(0.2)
    c.cs[A_V2] = h.transducer_gain_V_m * 0.05            # the TD already on the plan's speed
    u = c(TickSignals(0.0, 1e-3, 0.2, 0.05, 0.0, 0.2, 0.0, 0.0))
    b0 = params.controller("adrc").b0_scale * nominal_velocity_gain_per_V(h)
    assert c.terms["ff"] == pytest.approx(h.transducer_gain_V_m * 0.05 / b0, rel=1e-12)
    assert u == pytest.approx(c.terms["ff"] + c.terms["u0"], rel=1e-12)


@pytest.mark.parametrize("which", ["tf", "pid"])
def test_chain_inference_equals_the_general_one(which):
    """The chain path (two sets per input, the rules they meet, the closed-form centroid) gives
    the general one's outputs (every set's membership, every rule, every piece sorted) to
    round-off, over the inputs' whole range, beyond it (clipped) and on the set peaks."""
    from rnmujoco.control.fuzzy import pid_fuzzy, tf_fuzzy
    surf = (fuzzy.tf_adrc_system_compiled() if which == "tf" else
            fuzzy.fuzzy_pid_system_compiled())
    n = surf.n
    fast = surf.flat.copy()
    general = surf.flat.copy()
    rules = 1 + n + (9 + 15 if which == "tf" else 21)
    flags = rules + (27 if which == "tf" else 147)
    assert fast[flags] == 1.0 and fast[flags + 1] == 1.0     # both set families are chains
    general[flags:flags + 2] = 0.0
    rng = np.random.default_rng(5)
    if which == "tf":
        pts = np.vstack([rng.uniform(-0.2, 1.2, (4000, 3)), np.round(rng.uniform(0, 1, (500, 3))
                                                                     * 4) / 4])
        worst = max(abs(tf_fuzzy(fast, *p) - tf_fuzzy(general, *p)) for p in pts)
    else:
        pts = np.vstack([rng.uniform(-4, 4, (4000, 2)), np.round(rng.uniform(-3, 3, (500, 2)))])
        a, b = np.zeros(3), np.zeros(3)
        worst = 0.0
        for p in pts:
            pid_fuzzy(fast, p[0], p[1], a)
            pid_fuzzy(general, p[0], p[1], b)
            worst = max(worst, float(np.abs(a - b).max()))
    assert worst < 1e-13
