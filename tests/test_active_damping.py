"""Active damping (the load pressure's high-passed change fed back) and the linear loops that
judge it: its sign, that a static load passes nothing, its high-pass's decay, that the ADRC
pair's observer integrates the command without it, and that at its physics gain it damps the
arm's first hydraulic mode in closed loop."""

import math

import numpy as np
import pytest

from rnmujoco.control.controllers import make_controller
from rnmujoco.control.controllers.layout import A_BU, A_U
from rnmujoco.control.signals import TickSignals
from rnmujoco.errors import ParameterError

SECTIONS = {"pid": "controllers.pid", "fuzzy-pid": "controllers.fuzzy-pid",
            "adrc": "controllers.adrc", "tf-adrc": "controllers.tf-adrc"}
K_V_PER_MPA, CORNER = 10.0, 2.0
P1, P2 = 9e6, 6e6


def _with_ad(params, name, k=K_V_PER_MPA, corner=CORNER):
    return params.replace(SECTIONS[name], active_damping_V_per_MPa=k,
                          active_damping_corner_rad_s=corner)


def _run(params, name, p1_of_tick, n=200, dt=1e-3):
    """The controller held on its reference (e = 0) while P1 follows ``p1_of_tick``."""
    c = make_controller(name, params)
    c.reset(0.2)
    out = []
    for k in range(n):
        out.append((c(TickSignals(k * dt, dt, 0.2, 0.0, 0.0, 0.2, p1_of_tick(k), P2)),
                    c.terms["ad"]))
    return np.array(out), c


@pytest.mark.parametrize("name", list(SECTIONS))
def test_a_static_load_passes_nothing_and_a_pressure_rise_commands_against_it(params, name):
    """On the reference with a constant load pressure the term stays 0; a step of P1 by 1 MPa
    at tick 100 commands -K x 1 MPa x exp(-w dt) (a retracting flow that relieves the cap
    side), and the high-pass lets it decay as exp(-w t)."""
    p = _with_ad(params, name)
    dt = 1e-3
    out, _ = _run(p, name, lambda k: P1 + (1e6 if k >= 100 else 0.0), n=1100, dt=dt)
    ad = out[:, 1]
    assert np.all(ad[:100] == 0.0)
    a = math.exp(-CORNER * dt)
    assert ad[100] == pytest.approx(-K_V_PER_MPA * a, rel=1e-9)
    assert ad[1099] == pytest.approx(-K_V_PER_MPA * a ** 1000, rel=1e-6)


@pytest.mark.parametrize("name", list(SECTIONS))
def test_off_is_the_position_only_law(params, name):
    """Gain 0: the term is 0 and the command is the one without the feature's code, whatever
    the pressures do (the corner alone changes nothing)."""
    # the defaults have the damping on: the position-only law is the gain at 0
    base, _ = _run(params.replace(SECTIONS[name], active_damping_V_per_MPa=0.0), name,
                   lambda k: P1 + 1e5 * math.sin(0.05 * k))
    off, _ = _run(_with_ad(params, name, k=0.0, corner=7.0), name,
                  lambda k: P1 + 1e5 * math.sin(0.05 * k))
    assert np.array_equal(base, off)
    assert np.all(off[:, 1] == 0.0)


@pytest.mark.parametrize("name", list(SECTIONS))
def test_the_term_is_part_of_the_command(params, name):
    """With the feature on the command differs from the position-only one by the term (the
    PIDs add it in their sum; the ADRC pair's first command, before its observer has seen
    the difference, likewise)."""
    wave = lambda k: P1 + 1e5 * math.sin(0.05 * k)     # noqa: E731
    base, _ = _run(params.replace(SECTIONS[name], active_damping_V_per_MPa=0.0), name, wave,
                   n=30)
    on, _ = _run(_with_ad(params, name), name, wave, n=30)
    assert np.any(on[:, 1] != 0.0)
    k = int(np.argmax(np.abs(on[:, 1]) > 0))
    assert on[k, 0] - base[k, 0] == pytest.approx(on[k, 1], rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("name", ["adrc", "tf-adrc"])
def test_the_observer_integrates_the_command_without_the_damping(params, name):
    """b (u - u_ad): the observer models the damped plant, so the term is no disturbance it
    must estimate and cancel."""
    from rnmujoco.control.controllers.layout import C_BNOM
    p = _with_ad(params.replace(SECTIONS[name], spool_lag_model=0, gain_model="nominal"), name)
    out, c = _run(p, name, lambda k: P1 + (1e6 if k >= 3 else 0.0), n=4)
    assert c.terms["ad"] != 0.0
    assert c.cs[A_BU] == pytest.approx(c.cp[C_BNOM] * (c.cs[A_U] - c.terms["ad"]), rel=1e-12)


def test_the_published_adrc_refuses_it(published_params):
    with pytest.raises(ParameterError, match="active_damping_V_per_MPa = 5 with form = "
                                             "'published'"):
        published_params.replace("controllers.adrc", active_damping_V_per_MPa=5.0)


def test_a_negative_gain_is_refused(params):
    with pytest.raises(ParameterError, match="active_damping_V_per_MPa"):
        params.replace("controllers.pid", active_damping_V_per_MPa=-1.0)


# ------------------------------------------------------------------ the linear loops
@pytest.fixture(scope="module")
def middle_500(params):
    from rnmujoco.analysis.linear_loops import plant_point
    return plant_point(params, "arm", ("middle", 500.0))


def test_the_linear_law_of_a_pid_is_its_gains(params, middle_500):
    """A PID without derivative, feed-forward or damping: D = -Kp Kf on the rod, nothing on
    the pressures, and one state (the integrator, pole at z = 1)."""
    from rnmujoco.analysis.linear_loops import builtin_law
    p = params.replace("controllers.pid", kp=20.0, ki=30.0, kd=0.0,
                       active_damping_V_per_MPa=0.0)
    c = middle_500.cylinders[0]
    law = builtin_law("pid", p, "arm", middle_500.hold[c], float(middle_500.u0_V[0]))
    kf = params.hydraulics.transducer_gain_V_m
    dt = params.simulation.control_period_s
    assert law.A.shape == (1, 1) and law.A[0, 0] == pytest.approx(1.0, abs=1e-9)
    # the integrator adds Ki e dt before the sum: u = (Kp + Ki dt) e + I
    assert law.D[0, 0] == pytest.approx(-(20.0 + 30.0 * dt) * kf, rel=1e-6)
    assert law.D[0, 1] == pytest.approx(0.0, abs=1e-12)


def test_active_damping_at_its_physics_gain_damps_the_first_mode_in_closed_loop(params):
    """The PID's rule start (before MIGO) at the middle pose, 500 kg (crossover w_lim / 5, which the
    active damping allows): with the pressure feedback the closed loop is stable, Ms <= 2 and
    its first mode's damping far above the plant's own (0.04); the same gains without it are
    unstable (the mode's own damping cannot carry a crossover that high), and the
    position-only start (crossover w_lim / 15) is stable but barely damped."""
    from rnmujoco.analysis.linear_loops import analyse
    from rnmujoco.control.design import LOOP_GAIN_AT_LIMIT, LOOP_GAIN_AT_LIMIT_DAMPED
    from rnmujoco.experiments.search_space import rule_start
    start = rule_start("pid", params)
    on = params.replace("controllers.pid", **start)
    off = params.replace("controllers.pid", **{**start, "active_damping_V_per_MPa": 0.0})
    f = LOOP_GAIN_AT_LIMIT / LOOP_GAIN_AT_LIMIT_DAMPED
    slow = params.replace("controllers.pid", **{**start, "active_damping_V_per_MPa": 0.0,
                                                "kp": start["kp"] * f, "ki": start["ki"] * f ** 2})
    pt = [("middle", 500.0)]
    r_on, r_off, r_slow = (analyse("pid", q, "arm", pt)[0] for q in (on, off, slow))
    assert r_on.stable and max(r_on.ms.values()) <= 2.0 and r_on.zeta_first > 0.2
    assert not r_off.stable
    assert r_slow.stable and r_slow.zeta_first < 0.05


def test_the_linear_margins_match_the_closed_loop_identification(params):
    """The engineered ADRC with its active damping (the rule start: one b0, the nominal gain
    model) at the middle pose with 500 kg: Ms from the linear loops within 2 % of the
    multisine identified in the simulated closed loop (analysis.loop_response), per
    cylinder; a plug-in's identified controller response gives the same Ms as the built-in's
    exact law. (With gain_model = "load", b switched by the command's direction, the linear
    law about the holding state misses the switch: an earlier tuning's ADRC had DE 1.40
    linear against 1.46 identified; docs/results.md.)"""
    from rnmujoco.analysis.linear_loops import analyse
    from rnmujoco.analysis.loop_response import measure_loop
    from rnmujoco.experiments.search_space import rule_start
    params = params.replace("controllers.adrc", **rule_start("adrc", params))
    pt = [("middle", 500.0)]
    lin = analyse("adrc", params, "arm", pt)[0]
    measured = measure_loop("adrc", "middle", 500.0, params)
    for c, r in measured.items():
        assert r.status == "ok", c
        assert lin.ms[c] == pytest.approx(r.margins.ms, rel=0.02), c
    plug = analyse(BuiltinAsPlugin, params, "arm", pt)[0]
    for c in lin.ms:
        assert plug.ms[c] == pytest.approx(lin.ms[c], rel=0.01), c


class BuiltinAsPlugin:
    """The built-in ADRC behind the plug-in protocol (record form), so the linear loops
    identify its response instead of differentiating its compiled step."""

    signals = True
    name = "adrc-as-plugin"

    def __init__(self, cylinder, params):
        self.inner = make_controller("adrc", params, "arm")

    def reset(self, measured_m):
        self.inner.reset(measured_m)

    def __call__(self, sig):
        return self.inner(sig)
