"""A controller's loops identified in closed loop while the rods move along the planned arc:
the check of the frozen-time linear model (``linearize(..., moving=True)``) by simulation.

Holding, :mod:`rnmujoco.analysis.loop_response` breaks the loop at the valves in a periodic
steady state. Moving, nothing is periodic: the arc's own commands (feed-forward, lag, the
seals' friction) leak into every line of a window. So each point takes two runs of the arc
case, alike tick by tick (the same plant, controllers and sensor noise): one as it is, one with
a small multisine added at both valves from ``settle_s`` before a window of one period centred
on the point's time. Their difference is the loop's response to the injection about the moving
trajectory (exact for a linear loop, to second order in the injection for this one), and on the
window

    L(jw) = -dU_c(jw) / dU(jw)

per excited line, dU_c and dU the differences of the controller's command and of the valve's
command between the runs.

* The window is short (3 s by default: lines 1/3 Hz apart; of every three one is AC's, one
  DE's, one quiet) because the operating point moves: the result is the loop over the window,
  where the linear model is frozen at its centre.
* While the arm moves, the clamp head's pin slides, and the head's pendulum swing (about
  0.7 Hz) keeps almost no damping (its pin friction is a constant torque then: the frozen-time
  model gives zeta about 0.002, a time constant of minutes). Its free ringing from the
  injection's start never decays inside a window. So the lines within :data:`MODE_GUARD_HZ` of
  the frozen-time plant's lightly damped modes (zeta < :data:`LIGHT_ZETA`) are left quiet, and
  the spectra come from a least-squares fit on the window of the excited lines plus each such
  mode's free response and a straight-line trend, instead of a DFT (which would smear them
  over the lines). The loop's response at such a mode is therefore not measured: the linear
  model's stands.
* What the fit leaves on the quiet lines, relative to the injection's line, is the
  ``distortion``: the loop changing inside the window (the first hydraulic mode sweeps with
  the pose), nonlinearity, what the fit does not model.

The seals' dry friction stays as the parameters have it (the rods slide: the injection, about
0.02 mm/s of rod speed, does not stop them).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from rnmujoco.analysis.loop_response import (
    DEFAULT_RMS_V,
    MAX_DISTORTION,
    LoopResponse,
    _dry,
    multisine,
)
from rnmujoco.analysis.margins import loop_margins
from rnmujoco.analysis.verification import without_dry_friction
from rnmujoco.errors import UserError
from rnmujoco.params import Params

__all__ = ["measure_moving_loop", "linear_on_lines", "ms_on_lines", "window_fits",
           "MOVING_PERIOD_S", "MOVING_BAND_HZ", "MOVING_SETTLE_S", "MODE_GUARD_HZ", "LIGHT_ZETA"]

#: the window [s]: one period of the multisine, centred on the point's time
MOVING_PERIOD_S = 3.0
#: the band [Hz]: from the window's first line to above the arm's hydraulic modes
MOVING_BAND_HZ = (1.0 / 3.0, 60.0)
#: the injection starts this long before the window [s] (the loop's response to its start
#: decays; a point near the arc's start settles less, down to none at all)
MOVING_SETTLE_S = 1.0
#: a mode of the frozen-time plant damped less than this rings through the window ...
LIGHT_ZETA = 0.05
#: ... and no line within this distance of it is excited [Hz]
MODE_GUARD_HZ = 0.15


def window_fits(t_s: float, period_s: float = MOVING_PERIOD_S) -> bool:
    """Whether a window of ``period_s`` centred on ``t_s`` lies inside the planned arc (its
    first and last half window do not: there the plan is at or near rest)."""
    return 0.5 * period_s <= t_s <= _arc_end_s() - 0.5 * period_s + 1e-9


def _arc_end_s() -> float:
    from rnmujoco.control.trajectory import plan_arc
    return plan_arc(round_trip=True).end_time_s


def _window(t_s: float, period_s: float, settle_s: float, dt: float):
    """(first tick of the injection, first tick of the window) for a window centred on
    ``t_s``."""
    if not window_fits(t_s, period_s):
        end = _arc_end_s()
        raise UserError(f"moving point t = {t_s:g} s is not allowed with a {period_s:g} s "
                        f"window; allowed: {0.5 * period_s:g} to {end - 0.5 * period_s:g} s "
                        "on the arc")
    w0 = int(round((t_s - 0.5 * period_s) / dt))
    return max(0, w0 - int(round(settle_s / dt))), w0


def light_modes(params: Params, t_s: float, load_kg: float, hi_hz: float) -> list[complex]:
    """The frozen-time plant's modes (s, rad/s, upper half plane) below ``hi_hz`` damped less
    than :data:`LIGHT_ZETA`: the clamp head's swing while its pin slides."""
    from rnmujoco.analysis.linear_loops import plant_point
    m = plant_point(params, "arm", (t_s, load_kg, "moving")).model     # cached per plant
    s = np.log(np.linalg.eigvals(m.A).astype(complex)) / m.dt_s
    return [complex(x) for x in s if x.imag > 1e-6 and abs(x) < 2 * math.pi * hi_hz
            and -x.real / abs(x) < LIGHT_ZETA]


def _fit(x: np.ndarray, basis: np.ndarray, n_trend: int, lines: np.ndarray):
    """Least squares of ``x`` on ``basis`` (trend and modes first, then cos, sin per line):
    each line's complex amplitude (x ~ Re(X exp(j w t))) and the residual."""
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    X = coef[n_trend::2] - 1j * coef[n_trend + 1::2]
    return dict(zip(lines.tolist(), X)), x - basis @ coef


def measure_moving_loop(controller, t_s: float, load_kg: float | None = None,
                        params: Params | None = None, *, seed: int = 0,
                        rms_V: float = DEFAULT_RMS_V, band_hz=MOVING_BAND_HZ,
                        period_s: float = MOVING_PERIOD_S, settle_s: float = MOVING_SETTLE_S,
                        dry_friction: bool = True) -> dict[str, LoopResponse]:
    """Each cylinder's loop transfer function (the other loop closed) identified while the
    arm moves along the planned arc with ``controller`` at ``t_s`` s of the arc and a
    clamp-head load ``load_kg`` (module doc): {cylinder: LoopResponse} with ``status`` "ok"
    or "distorted" (above :data:`~rnmujoco.analysis.loop_response.MAX_DISTORTION`),
    ``info["method"]`` "moving", ``info["guarded_modes_hz"]`` the modes whose lines were left
    quiet. ``dry_friction=False``: the seals' dry friction left out. A run that diverges
    raises :class:`~rnmujoco.errors.DivergenceError`."""
    from rnmujoco.control.controllers.plugins import resolve_controller
    from rnmujoco.physics.model import CYLINDERS
    from rnmujoco.simulation.loop import run_loop
    from rnmujoco.simulation.runner import make_loop
    from rnmujoco.simulation.scenarios import arc, first_seconds
    if params is None:
        from rnmujoco.params import load_params
        params = load_params()
    if not rms_V > 0:
        raise UserError(f"rms_V = {rms_V!r} is not allowed; allowed: > 0 V")
    p = params if dry_friction else without_dry_friction(params)
    kg = params.arm.clamp_head_load_kg if load_kg is None else float(load_kg)
    dt = p.simulation.control_period_s
    tick0, w0 = _window(float(t_s), period_s, settle_s, dt)
    modes = light_modes(p, float(t_s), kg, band_hz[1])
    # one period, periodic over the window (its first tick the window's)
    inj = multisine(CYLINDERS, dt, band_hz, period_s, w0 * dt, 1, rms_V, seed,
                    avoid_hz=[s.imag / (2 * math.pi) for s in modes], guard_hz=MODE_GUARD_HZ)
    n_p, n, lines, quiet = inj.period_ticks, inj.n_ticks, inj.lines, inj.quiet
    off = np.arange(n) < tick0                             # nothing added before the settling
    kick = {c: np.where(off, 0.0, inj.signals[c]) for c in CYLINDERS}
    sc = first_seconds(arc(None, dt, 0, kg), (n - 1) * dt)
    choice = resolve_controller(controller)
    base = run_loop(make_loop(dataclasses.replace(
        sc, valve_kick_V={c: np.zeros(n) for c in CYLINDERS}), choice, p))
    excited = run_loop(make_loop(dataclasses.replace(sc, valve_kick_V=kick), choice, p))
    t = np.arange(n_p) * dt
    excited_lines = np.sort(np.concatenate(list(lines.values())))
    cols = [np.ones(n_p), t / t[-1]]
    for s in modes:
        e = np.exp(s * t)
        cols += [e.real, e.imag]
    n_trend = len(cols)
    w = 2 * math.pi * np.arange(n_p) / n_p
    for k in excited_lines:
        cols += [np.cos(k * w), np.sin(k * w)]
    basis = np.array(cols).T
    info = {"controller": choice.label, "method": "moving", "rms_V": rms_V, "seed": seed,
            "dry_friction": _dry(p), "t_s": float(t_s), "load_kg": kg,
            "window_s": (w0 * dt, n * dt),
            "guarded_modes_hz": [s.imag / (2 * math.pi) for s in modes]}
    out = {}
    for c in CYLINDERS:
        k = lines[c]
        X_uc, resid = _fit((excited.data[c]["u_ctrl_V"] - base.data[c]["u_ctrl_V"])[w0:],
                           basis, n_trend, excited_lines)
        X_u, _ = _fit((excited.data[c]["u_V"] - base.data[c]["u_V"])[w0:],
                      basis, n_trend, excited_lines)
        L = -np.array([X_uc[j] for j in k]) / np.array([X_u[j] for j in k])
        q = quiet[quiet < n_p // 2]
        level = float(np.abs(np.fft.rfft(resid)[q]).max() * 2.0 / n_p
                      / (rms_V * math.sqrt(2.0 / len(k)))) if len(q) else 0.0
        f = inj.freq_hz(c)
        r = LoopResponse(c, f, L, L[None, :], dt, loop_margins(f, L), level,
                         "ok" if level <= MAX_DISTORTION else "distorted", info=dict(info))
        r.info["rod_speed_mm_s"] = float(np.mean(np.abs(np.diff(
            base.data[c]["pos_m"][w0:n]))) / dt * 1e3)
        out[c] = r
    return out


def linear_on_lines(point_analysis, cylinder: str, freq_hz: np.ndarray) -> np.ndarray:
    """The linear model's loop (``analyse(..., keep_response=True)``) at ``freq_hz``,
    interpolated in log frequency (real and imaginary parts): to set beside an identified
    one."""
    pa = point_analysis
    i = pa.cylinders.index(cylinder)
    x, L = np.log(pa.freq_hz), pa.L[:, i]
    xi = np.log(np.asarray(freq_hz, float))
    return np.interp(xi, x, L.real) + 1j * np.interp(xi, x, L.imag)


def ms_on_lines(L: np.ndarray) -> float:
    """max |1 / (1 + L)| over the given lines."""
    return float(np.max(np.abs(1.0 / (1.0 + np.asarray(L)))))
