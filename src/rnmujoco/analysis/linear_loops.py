"""Loop margins and closed-loop poles from the linear model: the plant's linearisation about a
held pose (:mod:`rnmujoco.analysis.linearize`, the seals' dry friction off) times each
controller's linear law, fast enough to judge a tuning candidate before any run of it.

* The plant: the discrete model at the control period, valve commands -> (both rods, each
  cylinder's P1 and P2), held at the arm's 9 points (the arc's start, middle and target with
  0 / 500 / 1000 kg) or the bench's; cached per plant (the controllers' sections are not part
  of the key), so a tuning linearises each point once.
* A built-in's law: its compiled step (:func:`rnmujoco.control.controllers.step.
  controller_step`) differentiated about its holding state (integrator or observer at the
  holding command u0), inputs (measured rod, P1, P2), states those inputs reach and the output
  sees; exact, so the closed loop's poles follow. A plug-in's (a Python object whose state is
  its own): its frequency response, identified on the controller alone by a multisine at each
  input, on interleaved lines, about the holding signals; no poles (a plug-in's closed loop is
  judged by its margins and its runs).
* The loop at a time (:func:`loop_at_a_time`): with T = -K P the 2 x 2 transfer from the
  commands to the controllers' commands, cylinder 1's loop with the other one closed is
  L1 = T11 - T12 T21 / (1 + T22), as the closed-loop identification measures it
  (:mod:`rnmujoco.analysis.loop_response`); Ms = max |1 / (1 + L)| over the band, refined
  around its peak.
* The first hydraulic mode's closed-loop damping: the closed loop's pole pair nearest to the
  open loop's first mode (the plant's own).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

import numpy as np

from rnmujoco.analysis import linearize as lin
from rnmujoco.params import Params

__all__ = ["ARM_POINTS", "MOVING_POINTS", "BENCH_POINTS", "LinearLaw", "PointAnalysis", "plant_point",
           "builtin_law", "identified_response", "loop_at_a_time", "analyse", "max_ms", "plant_key",
           "MS_LIMIT", "CLOSED_LOOP_ZETA_MIN"]

#: the arm's points: the arc's start, middle and target with 0 / 500 / 1000 kg
ARM_POINTS = tuple((pose, kg) for pose in ("start", "middle", "target")
                   for kg in (0.0, 500.0, 1000.0))
#: the arm's moving points: a quarter and half way out, half way back (times on the arc, s),
#: at each load, frozen in time while the rods move at the plan's speed (linearize(moving=True))
MOVING_POINTS = tuple((t, kg, "moving") for t in (2.5, 5.0, 15.0) for kg in (0.0, 500.0, 1000.0))
#: the bench's points: each cylinder at a quarter, half and three quarters of its stroke
BENCH_POINTS = tuple((cyl, frac) for cyl in ("AC", "DE") for frac in (0.25, 0.5, 0.75))
#: the modulus margin a loop must keep (Ms <= 2: a 6 dB gain margin, 29 degrees of phase)
MS_LIMIT = 2.0
#: the closed loop's first hydraulic mode must keep at least this damping ratio
CLOSED_LOOP_ZETA_MIN = 0.05
#: a closed-loop pole growing slower than this [1/s] (a time constant over 10^4 s) is no
#: instability of the loop (the head pin's soft stiction constraint leaves one at ~1e-6)
GROWTH_LIMIT_1_S = 1e-4
#: the band the margins are judged over [Hz]: 0.01 Hz to the control rate's Nyquist
BAND_HZ = (0.01, 499.0)
N_FREQ = 1500


# ---------------------------------------------------------------- the plant, per point
def plant_key(params: Params, dry_friction: bool = False) -> str:
    """A hash of the plant the linear models depend on: everything but the controllers, with
    the seals' dry friction removed (as the held linearisation removes it), so that plants that
    differ only by it share one model; ``dry_friction``: kept (a moving point's model slides
    against it)."""
    from rnmujoco.analysis.verification import without_dry_friction
    p = params if dry_friction else without_dry_friction(params)
    d = {k: v for k, v in p.as_dict().items() if not k.startswith("controllers.")}
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()


@dataclass
class PlantPoint:
    """One held point's linear plant and what a controller needs to hold it: the model, its
    holding commands ``u0_V``, each cylinder's rod position and chamber pressures there, its
    frequency response ``frd`` on ``freq_hz`` (outputs x inputs), its first mode [rad/s]."""

    label: str
    model: lin.LinearModel
    cylinders: tuple[str, ...]
    u0_V: np.ndarray
    hold: dict[str, tuple[float, float, float]]
    freq_hz: np.ndarray
    frd: np.ndarray
    first_mode_rad_s: float


_PLANTS: dict[tuple, PlantPoint] = {}


def plant_point(params: Params, plant: str, point) -> PlantPoint:
    """The linear plant at ``point`` (arm: (pose, load_kg); bench: (cylinder, stroke
    fraction)), cached on the plant's parameters."""
    moving = plant == "arm" and len(point) > 2 and point[2] == "moving"
    key = (plant_key(params, dry_friction=moving), plant, point)
    if key not in _PLANTS:
        _PLANTS[key] = _make_plant_point(params, plant, point)
    return _PLANTS[key]


def _make_plant_point(params: Params, plant: str, point) -> PlantPoint:
    from rnmujoco.analysis.damping import first_mode
    from rnmujoco.analysis.verification import without_dry_friction
    p = without_dry_friction(params)
    if plant == "arm":
        # (pose, load) held; (pose, load, "moving"): frozen in time at the plan's speed there
        pose, kg = point[:2]
        moving = len(point) > 2 and point[2] == "moving"
        model = lin.linearize(pose, kg, params, moving=moving)
        arm = lin.arm_at_pose(p, pose, kg)
        w1 = float(arm.hydraulic_modes()[0][0])
        label = f"{lin.pose_label(pose)} {kg:g} kg" + (" moving" if moving else "")
    elif plant == "bench":
        cyl, frac = point
        bench = lin.bench_at(p, cyl, frac)
        u0 = lin.holding_equilibrium(bench)
        model = lin.linearize_plant(bench, u0, p.simulation.control_period_s,
                                    name=f"bench {cyl} {frac:g}")
        cyl_obj = bench.hydraulics[cyl]
        w1 = math.sqrt(cyl_obj.oil_spring_N_m(frac * bench.stroke_m(cyl)) / p.bench.mass_kg)
        label = f"{cyl} {frac:g} stroke"
    else:
        raise ValueError(f"plant = {plant!r} is not allowed; allowed: 'arm', 'bench'")
    cyls = tuple(n[2:-2] for n in model.outputs if n.startswith("y_"))
    y = dict(zip(cyls, model.y0[:len(cyls)]))
    hold = {c: (float(y[c]), float(model.y0[len(cyls) + 2 * i]),
                float(model.y0[len(cyls) + 2 * i + 1])) for i, c in enumerate(cyls)}
    freq = np.geomspace(*BAND_HZ, N_FREQ)
    w1 = first_mode(model, w1)[0] if any(True for _ in model.modes()) else w1
    return PlantPoint(label, model, cyls, np.asarray(model.u0_V), hold, freq,
                      _frd(model.A, model.B, model.C, model.D, freq, model.dt_s), w1)


def _frd(A, B, C, D, freq_hz, dt) -> np.ndarray:
    """C (zI - A)^-1 B + D at z = exp(j w dt), (n_freq, outputs, inputs)."""
    z = np.exp(2j * math.pi * np.asarray(freq_hz) * dt)
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (len(z), *D.shape)).copy()
    m = z[:, None, None] * np.eye(n)[None] - A[None]
    x = np.linalg.solve(m, np.broadcast_to(B.astype(complex), (len(z), *B.shape)))
    return C[None] @ x + D[None]


# ---------------------------------------------------------------- a controller's linear law
@dataclass
class LinearLaw:
    """One cylinder's controller as a discrete linear system at the control period: state x,
    inputs (measured rod [m], P1 [Pa], P2 [Pa]), output the valve command [V]:
    x' = A x + B in, u = C x + D in."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt_s: float

    def frd(self, freq_hz) -> np.ndarray:
        """(n_freq, 3): the command's response to each input."""
        return _frd(self.A, self.B, self.C, self.D, freq_hz, self.dt_s)[:, 0, :]


def _hold_state(ctl, u0: float, p1: float, p2: float) -> None:
    """A built-in's integrating state where it holds the command ``u0`` with no error
    (:meth:`rnmujoco.control.controllers.base.Controller.hold`)."""
    ctl.hold(u0, p1, p2)


def _reachable_observable(A, B, C) -> np.ndarray:
    """The states the inputs reach and the output sees (structurally, by the nonzero entries):
    the others (a time counter, a flag, the TD driven by the reference alone) are no part of
    the law."""
    n = A.shape[0]
    nz = np.abs(A) > 0
    reach = np.abs(B).sum(axis=1) > 0
    for _ in range(n):
        new = reach | (nz[:, reach].any(axis=1))
        if (new == reach).all():
            break
        reach = new
    seen = np.abs(C).sum(axis=0) > 0
    for _ in range(n):
        new = seen | (nz[seen, :].any(axis=0))
        if (new == seen).all():
            break
        seen = new
    return np.flatnonzero(reach & seen)


def builtin_law(name: str, params: Params, plant: str, hold: tuple[float, float, float],
                u0: float) -> LinearLaw:
    """A built-in controller's linear law about its holding state at the rod position and
    chamber pressures ``hold`` with the holding command ``u0`` (central differences of its
    compiled step)."""
    from rnmujoco.control.controllers import make_controller
    from rnmujoco.control.controllers.step import controller_step
    from rnmujoco.control.signals import SIG_MEAS, SIG_P1, SIG_P2, signal_row
    ctl = make_controller(name, params, plant)
    y0, p1, p2 = hold
    dt = params.simulation.control_period_s
    ctl.check_dt(dt)
    ctl.reset(y0)
    sig = signal_row(y0, y0, dt, p1_Pa=p1, p2_Pa=p2)
    g3, g3n, g2, g2n = ctl.surfaces()
    kind = ctl.kind
    cp = ctl.cp
    _hold_state(ctl, u0, p1, p2)
    for _ in range(2):                  # the first tick starts the filters and flags
        controller_step(kind, cp, ctl.cs, g3, g3n, g2, g2n, sig, dt)
        _hold_state(ctl, u0, p1, p2)
    cs0 = ctl.cs.copy()

    def step(cs, s):
        work = cs.copy()
        u = controller_step(kind, cp, work, g3, g3n, g2, g2n, s, dt)
        return work, u
    n = len(cs0)
    A = np.zeros((n, n))
    C = np.zeros((1, n))
    for j in range(n):
        e = 1e-7 * max(1.0, abs(cs0[j]))
        a, b = cs0.copy(), cs0.copy()
        a[j] += e
        b[j] -= e
        (xa, ua), (xb, ub) = step(a, sig), step(b, sig)
        A[:, j] = (xa - xb) / (2 * e)
        C[0, j] = (ua - ub) / (2 * e)
    B = np.zeros((n, 3))
    D = np.zeros((1, 3))
    for k, (slot, e) in enumerate(((SIG_MEAS, 1e-9), (SIG_P1, 10.0), (SIG_P2, 10.0))):
        a, b = sig.copy(), sig.copy()
        a[slot] += e
        b[slot] -= e
        (xa, ua), (xb, ub) = step(cs0, a), step(cs0, b)
        B[:, k] = (xa - xb) / (2 * e)
        D[0, k] = (ua - ub) / (2 * e)
    keep = _reachable_observable(A, B, C)
    return LinearLaw(A[np.ix_(keep, keep)], B[keep], C[:, keep], D, dt)


# ---------------------------------------------------------------- a plug-in's response
def identified_response(choice, params: Params, plant: str, point: PlantPoint,
                        period_s: float = 4.0, amplitude=(1e-6, 1e3, 1e3)) -> np.ndarray:
    """A plug-in's linear response on ``point.freq_hz``, (n_freq, 2 commands, 6 inputs:
    each cylinder's rod, P1, P2): the controllers alone, about the holding signals, driven by
    a multisine on every input (its lines interleaved, ``amplitude`` [m, Pa, Pa] per line),
    one period settling, one measured; the response at the lines, interpolated in log
    frequency onto the band (a controller's response is smooth there)."""
    from rnmujoco.control.signals import TickSignals
    from rnmujoco.simulation.loop import FORM_POSITION, FORM_SIGNALS, call_form
    cyls = point.cylinders
    dt = params.simulation.control_period_s
    n_in = 3 * len(cyls)
    n = int(round(period_s / dt))
    t = np.arange(2 * n) * dt
    df = 1.0 / period_s
    lines = np.arange(1, int(0.5 / dt / df))              # up to Nyquist
    rng = np.random.default_rng(0)
    signals = np.zeros((n_in, 2 * n))
    own = {j: lines[j::n_in] for j in range(n_in)}
    for j in range(n_in):
        ph = rng.uniform(0, 2 * math.pi, len(own[j]))
        signals[j] = amplitude[j % 3] * np.sum(
            np.sin(2 * math.pi * np.outer(own[j] * df, t) + ph[:, None]), axis=0) / math.sqrt(
            len(own[j]))
    ctls = choice.make_all(cyls, params, plant)
    form = call_form(ctls[cyls[0]])
    for c in cyls:
        ctls[c].reset(point.hold[c][0])
    u = np.zeros((len(cyls), 2 * n))
    for k in range(2 * n):
        sigs = {}
        for i, c in enumerate(cyls):
            y0, p1, p2 = point.hold[c]
            sigs[c] = TickSignals(k * dt, dt, y0, 0.0, 0.0, y0 + signals[3 * i, k],
                                  p1 + signals[3 * i + 1, k], p2 + signals[3 * i + 2, k])
        if form == FORM_POSITION:
            for i, c in enumerate(cyls):
                u[i, k] = ctls[c](sigs[c].reference_m, sigs[c].measured_m, dt)
        elif form == FORM_SIGNALS:
            for i, c in enumerate(cyls):
                u[i, k] = ctls[c](sigs[c])
        else:
            out = ctls[cyls[0]](sigs)
            for i, c in enumerate(cyls):
                u[i, k] = out[c] if isinstance(out, dict) else out[i]
    # spectra of the second period (first differences: an integrator's drift leaves them)
    du = np.fft.rfft(np.diff(u[:, n - 1:], axis=1), axis=1)
    ds = np.fft.rfft(np.diff(signals[:, n - 1:], axis=1), axis=1)
    f = np.fft.rfftfreq(n, dt)
    out = np.zeros((len(point.freq_hz), len(cyls), n_in), dtype=complex)
    x = np.log(point.freq_hz)
    for j in range(n_in):
        idx = own[j]
        resp = du[:, idx] / ds[j, idx][None, :]
        for i in range(len(cyls)):
            xr = np.log(f[idx])
            out[:, i, j] = (np.interp(x, xr, resp[i].real) + 1j * np.interp(x, xr, resp[i].imag))
    return out


# ---------------------------------------------------------------- the loops
def loop_at_a_time(P_sel: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Each cylinder's loop with the other(s) closed, (n_freq, n_cyl), from the plant's
    response to the commands at the controllers' inputs ``P_sel`` (n_freq, inputs, n_cyl) and
    the controllers' ``K`` (n_freq, n_cyl, inputs): T = -K P, L1 = T11 - T12 T21 / (1 + T22)
    (module doc)."""
    T = -np.einsum("fci,fij->fcj", K, P_sel)
    nc = T.shape[1]
    if nc == 1:
        return T[:, :, 0]
    if nc != 2:
        raise ValueError("loop at a time: one or two cylinders")
    l1 = T[:, 0, 0] - T[:, 0, 1] * T[:, 1, 0] / (1.0 + T[:, 1, 1])
    l2 = T[:, 1, 1] - T[:, 1, 0] * T[:, 0, 1] / (1.0 + T[:, 0, 0])
    return np.stack([l1, l2], axis=1)


def _sensor_rows(model: lin.LinearModel, cyls) -> list[int]:
    """The plant's output rows the controllers read: per cylinder its rod, P1, P2."""
    out = []
    for c in cyls:
        out += [model.outputs.index(f"y_{c}_m"), model.outputs.index(f"p1_{c}_Pa"),
                model.outputs.index(f"p2_{c}_Pa")]
    return out


@dataclass
class PointAnalysis:
    """One point's result: per cylinder ``ms`` (and where it peaks, ``ms_hz``); for a
    built-in the closed loop's fastest growth rate ``growth_1_s`` (its poles' largest real
    part in the s-plane; below :data:`GROWTH_LIMIT_1_S`: stable), the first
    hydraulic mode's closed-loop damping ``zeta_first`` and frequency ``omega_first_rad_s``
    (None for a plug-in); the loops' response ``L`` on ``freq_hz``."""

    label: str
    cylinders: tuple[str, ...]
    ms: dict[str, float]
    ms_hz: dict[str, float]
    growth_1_s: float | None = None
    zeta_first: float | None = None
    omega_first_rad_s: float | None = None
    freq_hz: np.ndarray | None = field(default=None, repr=False)
    L: np.ndarray | None = field(default=None, repr=False)

    @property
    def stable(self) -> bool | None:
        """No closed-loop pole grows faster than :data:`GROWTH_LIMIT_1_S` (a pole that slow
        is the head pin's stiction creeping, which no valve reaches); None for a plug-in."""
        return None if self.growth_1_s is None else self.growth_1_s < GROWTH_LIMIT_1_S

    def ok(self, ms_limit: float = MS_LIMIT, zeta_min: float = CLOSED_LOOP_ZETA_MIN) -> bool:
        """Within the margins the design must keep (Ms, and for a built-in stability and the
        first mode's damping)."""
        if max(self.ms.values()) > ms_limit or not np.isfinite(max(self.ms.values())):
            return False
        if self.growth_1_s is not None and (not self.stable
                                            or (self.zeta_first or 0.0) < zeta_min):
            return False
        return True


def _ms_peak(freq_hz, L) -> tuple[float, float]:
    """max |1 / (1 + L)| on the grid (the loop's response is smooth between its points,
    which lie 0.3 % apart)."""
    s = np.abs(1.0 / (1.0 + L))
    k = int(np.nanargmax(s))
    return float(s[k]), float(freq_hz[k])


def _closed_loop(point: PlantPoint, laws: list[LinearLaw], rows: list[int]):
    """The closed loop's state matrix: the plant and each cylinder's law (its inputs the
    plant's rows ``rows``, three per cylinder)."""
    m = point.model
    A, B, C = m.A, m.B, m.C
    nc = len(laws)
    Csel = C[rows]
    blocks = [law.A for law in laws]
    nx = A.shape[0]
    nk = sum(b.shape[0] for b in blocks)
    big = np.zeros((nx + nk, nx + nk))
    Dc = np.zeros((nc, 3 * nc))
    Cc = np.zeros((nc, nk))
    Bc = np.zeros((nk, 3 * nc))
    Ac = np.zeros((nk, nk))
    o = 0
    for i, law in enumerate(laws):
        k = law.A.shape[0]
        Ac[o:o + k, o:o + k] = law.A
        Bc[o:o + k, 3 * i:3 * i + 3] = law.B
        Cc[i, o:o + k] = law.C[0]
        Dc[i, 3 * i:3 * i + 3] = law.D[0]
        o += k
    big[:nx, :nx] = A + B @ Dc @ Csel
    big[:nx, nx:] = B @ Cc
    big[nx:, :nx] = Bc @ Csel
    big[nx:, nx:] = Ac
    return big


def analyse(controller, params: Params, plant: str = "arm", points=None,
            keep_response: bool = False, identify_once: bool = False) -> list[PointAnalysis]:
    """Every point's loops (module doc) for ``controller`` (a built-in name or any plug-in
    spec) on ``plant`` with ``params``. ``identify_once``: a plug-in's response identified
    at the first point with its cylinders only and used at the others (exact for a law
    linear in its inputs: what a tuning's pre-check takes, a fifth of the time for the arm's
    nine points)."""
    from rnmujoco.control.controllers.plugins import resolve_controller
    choice = resolve_controller(controller)
    points = (ARM_POINTS if plant == "arm" else BENCH_POINTS) if points is None else points
    out = []
    delay = params.sensing.delay_periods
    identified: dict[tuple, np.ndarray] = {}
    for pt in points:
        pp = plant_point(params, plant, pt)
        cyls = pp.cylinders
        rows = _sensor_rows(pp.model, cyls)
        P_sel = pp.frd[:, rows, :]                      # (f, 3 nc, nc)
        z = np.exp(2j * math.pi * pp.freq_hz * pp.model.dt_s)
        if choice.builtin is not None:
            laws = [builtin_law(choice.builtin, params, plant, pp.hold[c], float(pp.u0_V[i]))
                    for i, c in enumerate(cyls)]
            K = np.zeros((len(pp.freq_hz), len(cyls), 3 * len(cyls)), dtype=complex)
            for i, law in enumerate(laws):
                K[:, i, 3 * i:3 * i + 3] = law.frd(pp.freq_hz)
        else:
            laws = None
            if identify_once and cyls in identified:
                K = identified[cyls]
            else:
                K = identified[cyls] = identified_response(choice, params, plant, pp)
        if delay:
            K = K * (z ** -delay)[:, None, None]
        L = loop_at_a_time(P_sel, K)
        ms, ms_hz = {}, {}
        for i, c in enumerate(cyls):
            ms[c], ms_hz[c] = _ms_peak(pp.freq_hz, L[:, i])
        res = PointAnalysis(pp.label, cyls, ms, ms_hz)
        if laws is not None and not delay:
            big = _closed_loop(pp, laws, rows)
            lam = np.linalg.eigvals(big)
            s = np.log(lam.astype(complex)) / pp.model.dt_s
            res.growth_1_s = float(np.max(s.real))
            pairs = s[s.imag > 1e-6]
            if len(pairs):
                k = int(np.argmin(np.abs(np.abs(pairs) - pp.first_mode_rad_s)))
                res.omega_first_rad_s = float(abs(pairs[k]))
                res.zeta_first = float(-pairs[k].real / abs(pairs[k]))
        if keep_response:
            res.freq_hz, res.L = pp.freq_hz, L
        out.append(res)
    return out


def max_ms(results: list[PointAnalysis]) -> float:
    """The largest Ms over every point and cylinder."""
    return max(max(r.ms.values()) for r in results)
