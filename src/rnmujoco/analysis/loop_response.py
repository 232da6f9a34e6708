"""A controller's loop frequency response, measured in closed loop by breaking the loop at the
valve (a standard loop-breaking identification).

While the controller holds a pose, a small periodic multisine d is added at each valve command
(``ClosedLoop(..., u_add_V=...)``): the valve gets u = u_c + d, u_c being the controller's own
command. Around the loop u_c = -L u, so the loop transfer function seen from the valve input is

    L(jw) = -U_c(jw) / U(jw) = -S_d,uc(jw) / S_d,u(jw)

per excited frequency, from the cross-spectra of both signals with the injection (which
averages out what the injection did not cause: sensor noise, a transient's remainder). The two
cylinders are excited at once on interleaved lines of one period (of every three consecutive
lines one is AC's, one DE's, one stays quiet), so each line carries one cylinder's signal only
and -U_c/U on its own lines is that cylinder's loop with the other loop closed (loop at a
time); the quiet lines show what the injection did not cause. A closed loop that oscillates by
itself has no margins: it is then measured with the loop broken at every valve
(:func:`identify_broken_loops`).

It works for any controller the closed loop runs, built-in or plug-in. For a nonlinear one
(fuzzy gains, the TD's fhan) it is the small-signal response about the held pose: the
injection is 0.05 V RMS by default, inside the valve's underlap (about 0.9 V of command), where
the plant is linear too. The seals' dry friction is left out by default (a stuck rod would
break the loop at small signals; :func:`rnmujoco.analysis.verification.without_dry_friction`),
the viscous part stays. Margins: :mod:`rnmujoco.analysis.margins`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from rnmujoco.analysis.margins import Margins, frd_of, loop_margins
from rnmujoco.analysis.verification import without_dry_friction
from rnmujoco.control.controllers.step import controller_step
from rnmujoco.control.signals import (
    N_SIG,
    SIG_DT,
    SIG_MEAS,
    SIG_P1,
    SIG_P2,
    SIG_REF,
    SIG_REF_ACC,
    SIG_REF_VEL,
    SIG_T,
)
from rnmujoco.errors import UserError
from rnmujoco.params import Params

__all__ = ["Injection", "multisine", "LoopResponse", "holding_scenario", "identify_broken_loops",
           "bench_holding_scenario", "identify_loops", "measure_loop", "measure_bench_loop",
           "DEFAULT_BAND_HZ", "DEFAULT_RMS_V"]

DEFAULT_BAND_HZ = (0.1, 100.0)
#: the bench's band: its oil spring rings at 120-130 Hz (docs/hydraulics.md), above the arm's
BENCH_BAND_HZ = (0.1, 250.0)
DEFAULT_PERIOD_S = 30.0       # lines 1/30 Hz apart; each cylinder's 0.1 Hz apart (see below)
DEFAULT_PERIODS = 2
DEFAULT_SETTLE_S = 10.0       # the controller settles on the held pose (an observer learns the
#                               holding command), the loop on the signal
DEFAULT_RMS_V = 0.05          # inside the valve's underlap with the loop's response on top
#: relative RMS of the controllers' commands on the lines nobody excites, beyond which the
#: loop is not a linear loop in its periodic steady state at this amplitude (it oscillates by
#: itself, or noise or distortion swamp the injection)
MAX_DISTORTION = 0.1
#: the closed loop oscillates by itself when, in its first OSCILLATION_CHECK_S after settling
#: or its last, a controller's command varies by more than OSCILLATION_RMS times the
#: injection's RMS (a stable loop's command follows the injection: about its RMS)
OSCILLATION_CHECK_S = 3.0
OSCILLATION_RMS = 20.0
#: ... or when a quiet line of the command, persisting over the periods, exceeds this many
#: times the injection's RMS line (a small limit cycle, inside the valve's underlap)
OSCILLATING_DISTORTION = 5.0


@dataclass(frozen=True)
class Injection:
    """A periodic multisine per cylinder, one value per control tick (``signals``), exciting
    the DFT lines ``lines[cylinder]`` of one period of ``period_ticks``; the ``quiet`` lines
    between them carry no signal (what appears there was not caused by the injection).
    Analysed over ``periods`` periods from tick ``start_tick``."""

    signals: dict[str, np.ndarray]
    lines: dict[str, np.ndarray]
    quiet: np.ndarray
    period_ticks: int
    start_tick: int
    periods: int
    dt_s: float
    rms_V: float
    seed: int

    @property
    def n_ticks(self) -> int:
        return self.start_tick + self.periods * self.period_ticks

    def freq_hz(self, cylinder: str) -> np.ndarray:
        return self.lines[cylinder] / (self.period_ticks * self.dt_s)


def multisine(cylinders, dt_s: float, band_hz=DEFAULT_BAND_HZ, period_s: float = DEFAULT_PERIOD_S,
              settle_s: float = DEFAULT_SETTLE_S, periods: int = DEFAULT_PERIODS,
              rms_V: float = DEFAULT_RMS_V, seed: int = 0, avoid_hz=(),
              guard_hz: float = 0.0) -> Injection:
    """Random-phase multisines (equal amplitudes, phases uniform from ``seed``) on the lines
    k / period_s inside ``band_hz``: of every len(cylinders) + 1 consecutive lines one goes to
    each cylinder and one stays quiet. Each cylinder's signal has ``rms_V`` RMS. A cylinder's
    line closer than ``guard_hz`` to one of ``avoid_hz`` is left unexcited (a lightly damped
    mode's ringing would swamp it)."""
    lo, hi = (float(b) for b in band_hz)
    n_p = int(round(period_s / dt_s))
    nyquist = 0.5 / dt_s
    cylinders = tuple(cylinders)
    step = len(cylinders) + 1
    if not (0 < lo < hi < nyquist) or period_s * lo < 1.0 - 1e-9 or \
            (hi - lo) * period_s < 2 * step:
        raise UserError(f"identification band {lo:g}-{hi:g} Hz is not allowed; allowed: "
                        f"0 < low < high < {nyquist:g} Hz (half the control rate), low >= "
                        f"1 / period = {1.0 / period_s:g} Hz, at least {2 * step} lines")
    if periods < 1 or settle_s < 0 or not rms_V > 0:
        raise UserError("multisine: periods >= 1, settle_s >= 0 and rms_V > 0 are required")
    k_all = np.arange(int(math.ceil(lo * period_s - 1e-9)),
                      int(math.floor(hi * period_s + 1e-9)) + 1)
    rng = np.random.default_rng(seed)
    start = int(round(settle_s / dt_s))
    n = start + periods * n_p
    # periodic from tick 0: the settling part is the end of a period, so the loop is in its
    # periodic steady state when the analysed periods start
    idx = (np.arange(n) - start) % n_p
    signals, lines = {}, {}
    avoid = np.asarray(list(avoid_hz), float)
    for j, c in enumerate(cylinders):
        k = k_all[j::step]
        if len(avoid):
            k = k[np.min(np.abs(k[:, None] / period_s - avoid[None, :]), axis=1) >= guard_hz]
        if len(k) < 2:
            raise UserError(f"identification band {lo:g}-{hi:g} Hz leaves {c} {len(k)} line(s) "
                            f"away from the modes at {', '.join(f'{a:.2f}' for a in avoid)} Hz; "
                            "allowed: a band that leaves at least 2")
        spectrum = np.zeros(n_p // 2 + 1, dtype=complex)
        amp = rms_V * math.sqrt(2.0 / len(k))
        spectrum[k] = amp * np.exp(1j * rng.uniform(0.0, 2.0 * math.pi, len(k))) * n_p / 2.0
        signals[c] = np.fft.irfft(spectrum, n_p)[idx]
        lines[c] = k
    return Injection(signals, lines, k_all[len(cylinders)::step], n_p, start, periods, dt_s,
                     rms_V, seed)


@dataclass
class LoopResponse:
    """One cylinder's measured loop transfer function L(jw) (discrete loop, sampled at
    ``dt_s``) at ``freq_hz``, the estimate of each period alone (``per_period``), its margins,
    and how it was measured (``info``: ``method`` "closed" = injection in closed loop, the
    other loop closed; "broken" = the loop broken at every valve, each loop alone).

    ``status``: "ok"; or "oscillating" when the closed loop oscillated by itself (a limit
    cycle, ``info["oscillation_hz"]``, ``info["oscillation_mm"]``): the margins then come from
    the broken loop; or "distorted" when noise or nonlinearity swamp the injection
    (``distortion`` above :data:`MAX_DISTORTION`: raise the amplitude or the periods)."""

    cylinder: str
    freq_hz: np.ndarray
    L: np.ndarray
    per_period: np.ndarray
    dt_s: float
    margins: Margins
    distortion: float
    status: str = "ok"
    info: dict = field(default_factory=dict)

    def frd(self):
        """L as a python-control ``FrequencyResponseData`` (discrete at ``dt_s``)."""
        return frd_of(self.freq_hz, self.L, self.dt_s)

    @property
    def sensitivity(self) -> np.ndarray:
        """|S| = |1 / (1 + L)| at ``freq_hz``."""
        return np.abs(1.0 / (1.0 + self.L))

    def period_spread(self) -> float:
        """The largest difference between one period's estimate and the mean, relative to |L|,
        where 0.1 < |L| < 10 (around the crossover): what remains of transients and noise."""
        band = (np.abs(self.L) > 0.1) & (np.abs(self.L) < 10.0)
        if not band.any() or self.per_period.shape[0] < 2:
            return 0.0
        dev = np.abs(self.per_period[:, band] - self.L[band]) / np.abs(self.L[band])
        return float(dev.max())


def holding_scenario(pose, load_kg: float, n_ticks: int, control_period_s: float):
    """The arm holding the planned arc's ``pose`` (a constant reference at its rods, at rest
    there from the start) with a clamp-head load ``load_kg``: a
    :class:`~rnmujoco.simulation.scenarios.Scenario` named "hold" of ``n_ticks`` ticks, without
    the hold case's kick (:func:`~rnmujoco.simulation.scenarios.held_at_pose`)."""
    from rnmujoco.simulation.scenarios import held_at_pose
    return held_at_pose(pose, load_kg, n_ticks, control_period_s)


def bench_holding_scenario(cylinder: str, y_frac: float, n_ticks: int,
                           control_period_s: float):
    """The bench holding ``y_frac`` of its stroke with no external load."""
    from rnmujoco.physics.model import arm_geometry
    from rnmujoco.simulation.scenarios import Scenario
    y = y_frac * arm_geometry().stroke_m(cylinder)
    t = np.arange(n_ticks) * control_period_s
    return Scenario(name="hold", kind="bench", cylinders=(cylinder,), t_s=t,
                    reference_m={cylinder: np.full(n_ticks, y)},
                    reference_vel_m_s={cylinder: np.zeros(n_ticks)},
                    reference_acc_m_s2={cylinder: np.zeros(n_ticks)},
                    load_N={cylinder: np.zeros(n_ticks)}, initial_m={cylinder: y}, seed=0)


def _spectra(x: np.ndarray, inj: Injection) -> np.ndarray:
    """The DFT of each analysed period of the first difference of the per-tick signal x:
    (periods, lines). Differencing scales every line by the same 1 - exp(-jwT), so ratios
    keep, and turns a drift (an integrator's ramp from an offset) into a constant, which
    would otherwise leak across every line."""
    n_p, s0 = inj.period_ticks, inj.start_tick
    dx = np.diff(x[s0 - 1: s0 + inj.periods * n_p])
    return np.fft.rfft(dx.reshape(inj.periods, n_p), axis=1)


def _line_amplitudes(spectra: np.ndarray, lines: np.ndarray, n_p: int) -> np.ndarray:
    """|X| at ``lines`` of the signal itself, from the spectra of its first difference."""
    return np.abs(spectra) / np.abs(1.0 - np.exp(-2j * np.pi * lines / n_p))


def _distortion(uc_spectra: np.ndarray, d_spectra: np.ndarray, lines: np.ndarray,
                inj: Injection) -> tuple[float, bool]:
    """The largest line of the controller's command among the quiet lines in the last
    analysed period, relative to the injection's RMS line: what the command holds that the
    injection did not cause (a limit cycle shows as one large quiet line); and whether it
    persists (not below half its first period's: a transient decays, a limit cycle stays)."""
    if not len(inj.quiet):
        return 0.0, False
    q = _line_amplitudes(uc_spectra[:, inj.quiet], inj.quiet, inj.period_ticks).max(axis=1)
    d = _line_amplitudes(d_spectra, lines, inj.period_ticks)
    return float(q[-1] / math.sqrt(np.mean(d ** 2))), bool(q[-1] >= 0.5 * q[0])


def _response(c, f, s_num, s_den, inj, distortion, info) -> LoopResponse:
    L = -s_num.sum(axis=0) / s_den.sum(axis=0)
    level, persists = distortion
    status = "ok" if level <= MAX_DISTORTION else "distorted"
    r = LoopResponse(c, f, L, -s_num / s_den, inj.dt_s, loop_margins(f, L), level, status,
                     info=dict(info))
    r.info["persists"] = persists
    return r


def _plant_and_controllers(scenario, controller, params, equilibrium):
    from rnmujoco.analysis.linearize import holding_equilibrium
    from rnmujoco.control.controllers.plugins import resolve_controller
    from rnmujoco.simulation.runner import build_plant
    choice = resolve_controller(controller)
    plant = build_plant(scenario, params)
    u0 = holding_equilibrium(plant) if equilibrium else np.zeros(len(scenario.cylinders))
    return choice, plant, u0


def _loop(scenario, plant, controllers, params, inj, u_add):
    from rnmujoco.physics.sensing import make_sensing
    from rnmujoco.simulation.loop import ClosedLoop
    cyls = scenario.cylinders
    return ClosedLoop(plant, controllers, scenario.reference_m, scenario.reference_vel_m_s,
                      params.simulation.control_period_s, scenario.load_N, False,
                      scenario.head_force_N,
                      make_sensing(params, inj.n_ticks, len(cyls), scenario.seed),
                      {c: scenario.reference_acc(c) for c in cyls}, u_add_V=u_add)


def identify_loops(scenario, controller, params: Params, injection: Injection,
                   equilibrium: bool = True) -> dict[str, LoopResponse]:
    """Run ``controller`` on ``scenario`` with ``injection`` added at the valves and identify
    each cylinder's loop transfer function in closed loop (the other loop closed).
    ``equilibrium``: start the plant in its holding equilibrium
    (:func:`rnmujoco.analysis.linearize.holding_equilibrium`), so that little transient is
    left to settle. A loop that diverges raises :class:`~rnmujoco.errors.DivergenceError`."""
    from rnmujoco.simulation.loop import run_loop
    inj = injection
    if len(scenario.t_s) != inj.n_ticks:
        raise ValueError(f"scenario has {len(scenario.t_s)} ticks, the injection {inj.n_ticks}")
    choice, plant, _ = _plant_and_controllers(scenario, controller, params, equilibrium)
    cyls = scenario.cylinders
    controllers = {c: choice.make(c, params, scenario.kind) for c in cyls}
    loop = _loop(scenario, plant, controllers, params, inj, {c: inj.signals[c] for c in cyls})
    info = {"controller": choice.label, "method": "closed", "rms_V": inj.rms_V,
            "seed": inj.seed, "dry_friction": _dry(params)}
    # a loop that oscillates by itself shows it soon after settling (stop there), or, if it
    # grows slowly, by the end
    window = int(round(OSCILLATION_CHECK_S / inj.dt_s))
    check = min(inj.n_ticks, inj.start_tick + window)
    loop.advance(check)
    for seen in (slice(inj.start_tick, check), slice(inj.n_ticks - window, inj.n_ticks)):
        if seen.stop > loop.k:
            run_loop(loop)
        if any(np.std(loop.data[c]["u_ctrl_V"][seen]) > OSCILLATION_RMS * inj.rms_V
               for c in cyls):
            return {c: _oscillating(c, loop.data[c], seen, inj, info) for c in cyls}
    rec = loop.recording()
    out = {}
    for c in cyls:
        k = inj.lines[c]
        dk = _spectra(inj.signals[c], inj)[:, k]
        d = np.conj(dk)
        uc = _spectra(rec.data[c]["u_ctrl_V"], inj)
        u = _spectra(rec.data[c]["u_V"], inj)[:, k]
        out[c] = _response(c, inj.freq_hz(c), uc[:, k] * d, u * d, inj,
                           _distortion(uc, dk, k, inj), info)
    if any(r.distortion > OSCILLATING_DISTORTION and r.info["persists"] for r in out.values()):
        last = slice(inj.n_ticks - window, inj.n_ticks)     # a small, persisting limit cycle
        return {c: _oscillating(c, rec.data[c], last, inj, info) for c in cyls}
    return out


def _oscillating(c, data, seen, inj, info) -> LoopResponse:
    """The response of a loop found oscillating by itself: no L, the oscillation's frequency
    (the command's largest line) and amplitude (of the position error, sqrt(2) x its RMS)."""
    uc = data["u_ctrl_V"][seen]
    spec = np.abs(np.fft.rfft(uc - uc.mean()))
    hz = float(np.argmax(spec[1:]) + 1) / (len(uc) * inj.dt_s)
    err = data["ref_m"][seen] - data["pos_m"][seen]
    f = inj.freq_hz(c)
    nan = math.nan
    r = LoopResponse(c, f, np.full(len(f), nan + 0j), np.full((1, len(f)), nan + 0j),
                     inj.dt_s, Margins(nan, nan, nan, nan, nan, nan), math.inf, "oscillating",
                     info=dict(info))
    r.info.update(oscillation_hz=hz, oscillation_mm=float(np.std(err) * math.sqrt(2) * 1e3),
                  persists=True)
    return r


@njit(cache=True)
def _replay(kind, cp, cs, g3, g3n, g2, g2n, sig, dt):
    """A built-in controller's commands over the signal rows ``sig`` (ticks x N_SIG), by the
    compiled loop's own step."""
    out = np.empty(sig.shape[0])
    for k in range(sig.shape[0]):
        out[k] = controller_step(kind, cp, cs, g3, g3n, g2, g2n, sig[k], dt)
    return out


def identify_broken_loops(scenario, controller, params: Params,
                          injection: Injection) -> dict[str, LoopResponse]:
    """Each cylinder's loop transfer function with the loop broken at every valve: the plant
    is driven by its holding commands plus ``injection`` (compiled, the controllers out of the
    loop), then every controller is run tick by tick on what it would have measured (the same
    signals the compiled loop gives it), and L = -U_c / U. Each loop alone, the other valve
    held: this works when the closed loop is unstable, where :func:`identify_loops` cannot."""
    from rnmujoco.control.controllers import PID
    from rnmujoco.control.controllers.plugins import is_controller_object
    from rnmujoco.simulation.loop import is_compiled, run_loop
    inj = injection
    choice, plant, u0 = _plant_and_controllers(scenario, controller, params, True)
    cyls = scenario.cylinders
    kf = params.hydraulics.transducer_gain_V_m
    silent = replace(params.controller("pid", scenario.kind), kp=0.0, ki=0.0, kd=0.0,
                     velocity_feedforward=0)     # holds u0 + injection, no feedback
    rec = run_loop(_loop(scenario, plant, {c: PID(silent, params.hydraulics) for c in cyls},
                         params, inj,
                         {c: u0[i] + inj.signals[c] for i, c in enumerate(cyls)}))
    tc = params.simulation.control_period_s
    out = {}
    for c in cyls:
        ctl = choice.make(c, params, scenario.kind)
        data = rec.data[c]
        meas, ref = data["meas_m"], scenario.reference_m[c]
        if is_compiled(ctl):        # the compiled step, tick by tick, on the same rows
            ctl.check_dt(tc)
            ctl.reset(float(data["pos_m"][0]))
            sig = np.zeros((inj.n_ticks, N_SIG))
            sig[:, SIG_T] = np.arange(inj.n_ticks) * tc
            sig[:, SIG_DT] = tc
            sig[:, SIG_REF], sig[:, SIG_MEAS] = ref, meas
            sig[:, SIG_REF_VEL] = scenario.reference_vel_m_s[c]
            sig[:, SIG_REF_ACC] = scenario.reference_acc(c)
            sig[:, SIG_P1], sig[:, SIG_P2] = data["p1_Pa"], data["p2_Pa"]
            uc = _replay(ctl.kind, ctl.cp, ctl.cs, *ctl.surfaces(), sig, tc)
        else:
            assert is_controller_object(ctl)
            uc = np.empty(inj.n_ticks)
            ctl.reset(float(data["pos_m"][0]))
            for k in range(inj.n_ticks):
                uc[k] = float(ctl(float(ref[k]), float(meas[k]), tc))
        k = inj.lines[c]
        dk = _spectra(inj.signals[c], inj)[:, k]
        ucs = _spectra(uc, inj)
        info = {"controller": choice.label, "method": "broken", "rms_V": inj.rms_V,
                "seed": inj.seed, "dry_friction": _dry(params)}
        out[c] = _response(c, inj.freq_hz(c), ucs[:, k] * np.conj(dk), dk * np.conj(dk), inj,
                           _distortion(ucs, dk, k, inj), info)
    return out


def _dry(params: Params) -> bool:
    return bool(params.friction.enabled and params.friction.breakaway_N > 0)


def _injection(params, cylinders, seed, rms_V, band_hz, period_s, periods, settle_s):
    return multisine(cylinders, params.simulation.control_period_s, band_hz, period_s,
                     settle_s, periods, rms_V, seed)


def _measure(scenario, controller, p, inj, broken_if_oscillating):
    out = identify_loops(scenario, controller, p, inj)
    if broken_if_oscillating and any(r.status == "oscillating" for r in out.values()):
        closed = out
        out = identify_broken_loops(scenario, controller, p, inj)
        for c, r in out.items():
            r.status = "oscillating"
            r.info.update({k: closed[c].info[k] for k in ("oscillation_hz", "oscillation_mm")})
    return out


def measure_loop(controller, pose="middle", load_kg: float | None = None,
                 params: Params | None = None, *, seed: int = 0, rms_V: float = DEFAULT_RMS_V,
                 band_hz=DEFAULT_BAND_HZ, period_s: float = DEFAULT_PERIOD_S,
                 periods: int = DEFAULT_PERIODS, settle_s: float = DEFAULT_SETTLE_S,
                 dry_friction: bool = False, broken_if_oscillating: bool = True,
                 ) -> dict[str, LoopResponse]:
    """Each cylinder's loop transfer function with ``controller`` (a built-in name, a plug-in
    spec, class, factory or object) holding the arm at ``pose`` of the planned arc ("start",
    "middle", "target" or a time in s) with ``load_kg`` on the clamp head (default: the
    parameters'). In closed loop (loop at a time, the other loop closed); if the closed loop
    oscillates by itself, from the loop broken at both valves instead
    (``broken_if_oscillating``; status "oscillating"). ``seed``: the multisine's phases;
    ``dry_friction``: keep the seals' dry friction (then the result depends on the
    injection's amplitude)."""
    if params is None:
        from rnmujoco.params import load_params
        params = load_params()
    p = params if dry_friction else without_dry_friction(params)
    kg = params.arm.clamp_head_load_kg if load_kg is None else float(load_kg)
    from rnmujoco.analysis.linearize import pose_label
    from rnmujoco.physics.model import CYLINDERS
    inj = _injection(p, CYLINDERS, seed, rms_V, band_hz, period_s, periods, settle_s)
    sc = holding_scenario(pose, kg, inj.n_ticks, p.simulation.control_period_s)
    out = _measure(sc, controller, p, inj, broken_if_oscillating)
    for r in out.values():
        r.info.update(pose=pose_label(pose), load_kg=kg)
    return out


def measure_bench_loop(controller, cylinder: str = "AC", y_frac: float = 0.5,
                       params: Params | None = None, *, seed: int = 0,
                       rms_V: float = DEFAULT_RMS_V, band_hz=BENCH_BAND_HZ,
                       period_s: float = DEFAULT_PERIOD_S, periods: int = DEFAULT_PERIODS,
                       settle_s: float = DEFAULT_SETTLE_S, dry_friction: bool = False,
                       broken_if_oscillating: bool = True) -> LoopResponse:
    """:func:`measure_loop` on the single-cylinder bench holding ``y_frac`` of the stroke (the
    controller's bench parameters)."""
    if params is None:
        from rnmujoco.params import load_params
        params = load_params()
    p = params if dry_friction else without_dry_friction(params)
    inj = _injection(p, (cylinder,), seed, rms_V, band_hz, period_s, periods, settle_s)
    sc = bench_holding_scenario(cylinder, y_frac, inj.n_ticks, p.simulation.control_period_s)
    r = _measure(sc, controller, p, inj, broken_if_oscillating)[cylinder]
    r.info.update(plant="bench", y_frac=y_frac)
    return r
