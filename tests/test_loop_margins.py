"""Loop frequency responses measured in closed loop and their margins: against the linear
model, against the bench PID's loop in closed form, over seeds, against a destabilised gain
in simulation; a plug-in; the limit cycle of a loop that is unstable at small signals; the
margins command."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import rnmujoco
from rnmujoco.analysis import linearize as lin
from rnmujoco.analysis.analytic_loops import bench_pid_loop, pid_feedback
from rnmujoco.analysis.loop_response import (
    bench_holding_scenario,
    measure_bench_loop,
    measure_loop,
    multisine,
)
from rnmujoco.analysis.margins import loop_margins
from rnmujoco.analysis.verification import without_dry_friction
from rnmujoco.errors import UserError

SHORT = dict(period_s=10.0, periods=1, settle_s=3.0)     # 0.2 Hz apart: a cheaper test


@pytest.fixture(scope="module")
def params():
    """The defaults with the PID position-only (no active damping, one Kv): the closed forms
    and the linear loops below are of the PID's own law."""
    p = rnmujoco.load_params()
    for section in ("controllers.pid", "controllers.pid.bench"):
        p = p.replace(section, active_damping_V_per_MPa=0.0, gain_model="nominal")
    return p


@pytest.fixture(scope="module")
def bench_pid(params):
    return measure_bench_loop("pid", "AC", 0.5, params)


def _linear_bench_loop(params, freq_hz):
    """C(z) G(z) from the bench's linearised compiled step and the PID's discrete law."""
    p = without_dry_friction(params)
    plant = lin.bench_at(p, "AC", 0.5)
    u0 = lin.holding_equilibrium(plant)
    m = lin.linearize_plant(plant, u0, p.simulation.control_period_s)
    c = pid_feedback(p.controller("pid", "bench"), p.hydraulics.transducer_gain_V_m, m.dt_s)
    z = np.exp(2j * np.pi * freq_hz * m.dt_s)
    n = m.A.shape[0]
    g = np.array([(m.C[0] @ np.linalg.solve(zz * np.eye(n) - m.A, m.B))[0] for zz in z])
    return g * c(z)


def test_multisine_lines():
    inj = multisine(("AC", "DE"), 1e-3, (0.1, 100.0), 30.0, 5.0, 2, 0.05, seed=3)
    assert inj.n_ticks == 65000
    for c in ("AC", "DE"):
        d = inj.signals[c][inj.start_tick:]
        assert np.sqrt(np.mean(d ** 2)) == pytest.approx(0.05, rel=1e-9)
        spec = np.abs(np.fft.rfft(d[:inj.period_ticks]))
        assert np.all(spec[inj.lines[c]] > 1e-3 * spec.max())
        assert spec[inj.quiet].max() < 1e-9 * spec.max()         # nothing on the quiet lines
    assert not set(inj.lines["AC"]) & set(inj.lines["DE"])
    assert inj.freq_hz("AC")[0] == pytest.approx(0.1) and inj.freq_hz("DE")[-1] <= 100.0
    with pytest.raises(UserError, match="band"):
        multisine(("AC",), 1e-3, (0.1, 600.0))


def test_identification_reproduces_the_linear_model(params, bench_pid):
    """The measured L(jw) is the compiled step's linearisation times the PID's law."""
    r = bench_pid
    assert r.status == "ok" and r.info["method"] == "closed"
    expected = _linear_bench_loop(params, r.freq_hz)
    err = np.abs(r.L / expected - 1.0)
    assert np.median(err) < 1e-3 and np.percentile(err, 95) < 1e-2
    m = loop_margins(r.freq_hz, expected)
    assert r.margins.gm_db == pytest.approx(m.gm_db, abs=0.05)
    assert r.margins.pm_deg == pytest.approx(m.pm_deg, abs=0.1)


def test_bench_pid_margins_match_the_closed_form(params):
    """Against the loop derived from the hydraulic parameters (valve lag, flow gain, oil
    springs, mass: analytic_loops) within 10 % in GM and 5 degrees in PM. The simulator's
    semi-implicit 0.5 ms step advances the phase near the bench's 120-130 Hz oil-spring mode,
    so this compares at a 25 us step, where the scheme's own error is
    small; at the default step docs/analysis.md gives both. The gains are the bench PID's
    physics-based start (from the plant, docs/controllers.md), not the shipped tuning: a check
    of the plant and the measurement, not of where a search ended."""
    from rnmujoco.experiments.search_space import physics_start
    start = physics_start("pid", params, "bench")
    p = params.replace("simulation", timestep_s=2.5e-5)
    p = p.replace("controllers.pid.bench", **{k: v for k, v in start.items()
                                               if k in ("kp", "ki", "kd", "active_damping_V_per_MPa")})
    r = measure_bench_loop("pid", "AC", 0.5, p, band_hz=(1.0, 250.0), **SHORT)
    L = bench_pid_loop(without_dry_friction(p))
    a = loop_margins(r.freq_hz, L(np.exp(2j * np.pi * r.freq_hz * 1e-3)))
    gm_ratio = 10 ** ((r.margins.gm_db - a.gm_db) / 20)
    assert abs(gm_ratio - 1.0) < 0.10
    assert abs(r.margins.pm_deg - a.pm_deg) < 5.0
    assert a.gm_db > 6.0 and a.pm_deg > 30.0        # the closed form: a stable, damped loop


def test_identification_is_repeatable_over_seeds(params):
    """The multisine's random phases change nothing beyond 0.05 dB / 0.2 degrees."""
    ms = [measure_bench_loop("pid", "AC", 0.5, params, seed=s, **SHORT).margins
          for s in (0, 1, 2)]
    gm, pm, mss = ([getattr(m, k) for m in ms] for k in ("gm_db", "pm_deg", "ms"))
    assert max(gm) - min(gm) < 0.05
    assert max(pm) - min(pm) < 0.2
    assert max(mss) / min(mss) - 1.0 < 0.005


def _hold_with_gain(params, factor, seconds=4.0):
    """The bench PID with all gains times ``factor`` holding mid-stroke after a 0.1 mm step;
    returns the peak error [m] in the first and in the last half second."""
    from rnmujoco.simulation.runner import run_scenario
    p = without_dry_friction(params)
    pid = p.controller("pid", "bench")
    p = p.replace("controllers.pid.bench", kp=pid.kp * factor, ki=pid.ki * factor,
                  kd=pid.kd * factor)
    n = int(round(seconds / p.simulation.control_period_s))
    sc = bench_holding_scenario("AC", 0.5, n, p.simulation.control_period_s)
    sc.reference_m["AC"][:] += 1e-4
    rec = run_scenario(sc, "pid", p, record_terms=False)
    e = rec.data["AC"]["ref_m"] - rec.data["AC"]["pos_m"]
    fast = e - np.convolve(e, np.ones(25) / 25, mode="same")   # the oscillation near 90 Hz
    return np.abs(fast[100:600]).max(), np.abs(fast[-500:-20]).max()


def test_the_measured_gain_margin_predicts_instability(params, bench_pid):
    """Gains at 0.8 x the measured GM: the ringing decays. At 2 x: it grows into a sustained
    oscillation (a limit cycle the valve bounds: its flow gain halves past the underlap, then
    it saturates; it reaches it within the first half second), it does not leave the physical
    range."""
    gm = 10 ** (bench_pid.margins.gm_db / 20)
    first, last = _hold_with_gain(params, 0.8 * gm)
    assert last < 0.5 * first
    first, last = _hold_with_gain(params, 2.0 * gm)
    assert last > first and last > 50e-6


def test_plugin_controller_is_measured_like_a_builtin(params):
    """A Python plug-in P controller: its loop is kp Kf G(z), the same plant as the PID's."""
    class P:
        name = "p-only"

        def __init__(self, cylinder, prm):
            self.k = 100.0 * prm.hydraulics.transducer_gain_V_m

        def reset(self, measured_m):
            pass

        def __call__(self, reference_m, measured_m, dt_s):
            return self.k * (reference_m - measured_m)
    r = measure_bench_loop(P, "AC", 0.5, params, **SHORT)
    assert r.info["controller"] == "p-only" and r.status == "ok"
    pid = _linear_bench_loop(params, r.freq_hz)
    c = pid_feedback(params.controller("pid", "bench"), 200.0, 1e-3)
    g = pid / c(np.exp(2j * np.pi * r.freq_hz * 1e-3))
    assert np.median(np.abs(r.L / (100.0 * 200.0 * g) - 1.0)) < 1e-3


def _unstable_pair(model, pid, kf):
    """The closed loop's eigenvalues outside the unit circle, as s-plane roots [1/s]."""
    import control
    c = control.tf2ss(pid_feedback(pid, kf, model.dt_s))
    cl = control.feedback(model.ss(outputs="positions"), control.append(c, c))
    z = np.linalg.eigvals(cl.A)
    return np.log(z[np.abs(z) > 1.0]) / model.dt_s


def test_a_loop_unstable_at_small_signals_is_found_oscillating(params):
    """The arm PID with its gains raised (x2, x4, ... until the linear model's closed loop,
    without the seals' dry friction, has an unstable pair at a hydraulic mode): the simulation
    then has a limit cycle there, and the margins come from the loop broken at both valves."""
    from rnmujoco.experiments.search_space import rule_start
    model = rnmujoco.linearize("middle", 500.0, params)
    # from the position-only rule start (a stable loop), the gains raised until it is not
    start = rule_start("pid", params, active_damping=False)
    params = params.replace("controllers.pid", **start)
    pid = params.controller("pid")
    kf = params.hydraulics.transducer_gain_V_m
    for factor in (1.0, 2.0, 4.0, 8.0, 16.0):
        hot = dataclasses.replace(pid, kp=pid.kp * factor, ki=pid.ki * factor,
                                  kd=pid.kd * factor)
        s = _unstable_pair(model, hot, kf)
        if len(s):
            break
    assert len(s) and np.all(s.real > 0), "no gain up to x16 destabilises the linear loop"
    f_lin = np.abs(s.imag).max() / (2 * math.pi)
    p = params.replace("controllers.pid", kp=hot.kp, ki=hot.ki, kd=hot.kd)
    r = measure_loop("pid", "middle", 500.0, p, **SHORT)
    for x in r.values():
        assert x.status == "oscillating" and x.info["method"] == "broken"
        assert abs(x.info["oscillation_hz"] - f_lin) < 0.1 * f_lin
        # a limit cycle, not round-off: its amplitude grows with the gain's excess over the
        # boundary (15 um at the first factor that crosses it, the valve's clearances and the
        # hoses damping the mode)
        assert x.info["oscillation_mm"] > 0.005
        assert np.isfinite(x.L).all()


def test_margins_command_writes_its_folder(tmp_path):
    out = tmp_path / "m"
    res = subprocess.run([sys.executable, "-m", "rnmujoco.cli", "margins", "--controllers",
                          "tf-adrc", "--poses", "middle", "--load-kg", "500", "--out",
                          str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    names = {p.name for p in out.iterdir()}
    assert {"margins.csv", "margins.json", "report.md", "manifest.json", "bode-tf-adrc.png",
            "nyquist-tf-adrc.png"} <= names
    head = (out / "margins.csv").read_text().splitlines()[0].split(",")
    assert head[:12] == ["controller", "cylinder", "pose", "load_kg", "plant", "status",
                         "method", "gm_db", "pm_deg", "crossover_hz", "ms",
                         "phase_crossover_hz"]
    recs = json.loads((out / "margins.json").read_text())
    assert [r["cylinder"] for r in recs] == ["AC", "DE"]
    for r in recs:
        assert r["plant"] == "nominal" and r["pose"] == "middle" and r["status"] == "ok"
        # a finite, positive gain margin (the shipped TF-ADRC's: 15.7 dB here, 11.7-19.4 dB
        # over the 9 points; docs/results.md), a phase margin below 90 deg, Ms above 1
        assert 0.0 < r["gm_db"] < 60.0 and 0.0 < r["pm_deg"] < 90.0 and r["ms"] > 1.0
    assert "| tf-adrc | AC | middle | 500 |" in (out / "report.md").read_text()


@pytest.mark.parametrize("argv, message", [
    (["--poses", "top"], "pose 'top' is not allowed"),
    (["--poses", "30"], "pose 30.0 is not allowed"),
    (["--load-kg", "0,-5"], "load '-5' kg is not allowed"),
    (["--load-kg", "9000"], "static capacity"),
    (["--controllers", "pdi"], "unknown controller 'pdi'"),
])
def test_margins_bad_input_is_one_line(tmp_path, argv, message):
    res = subprocess.run([sys.executable, "-m", "rnmujoco.cli", "margins", "--out",
                          str(tmp_path / "m"), *argv], capture_output=True, text=True)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rnmujoco: error:") and message in lines[0]
    assert not (tmp_path / "m").exists()
