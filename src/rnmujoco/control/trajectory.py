"""Trajectory planning (paper §2.3; docs/model.md): clamp-head arc -> knots -> cylinder references.

1. Workspace path: a circle whose highest point is the target (dy/dx = 0 there, so the head
   arrives level) and which passes through the start: R = (dx^2 + dy^2) / (2 dy).
2. ``knots`` points equally spaced in x along the arc, each turned into the two pin-to-pin
   cylinder lengths by inverse kinematics, at equally spaced times over the motion.
3. Per cylinder, knot velocities by the heuristic: 0 where the slopes of the straight segments on
   either side change sign, else their mean; knot accelerations by the same rule applied to the
   knot velocities; velocity and acceleration 0 at the first and last knot.
4. Quintic polynomial segments between knots (eqs 7-9, with eq 9's "16 v0" read as 16 w0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from rnmujoco.errors import ParameterError, StrokeError, WorkspaceError
from rnmujoco.physics.kinematics import Kinematics, kinematics
from rnmujoco.physics.model import CYLINDERS

__all__ = [
    "DEFAULT_START_M", "DEFAULT_TARGET_M", "DEFAULT_KNOTS", "DEFAULT_DURATION_S",
    "Arc", "quintic_coefficients", "heuristic_knot_rates", "PiecewiseQuintic", "ArcPlan",
    "plan_arc",
]

DEFAULT_START_M = (1.5, 0.2)    # clamp head parked low and close to the base (x, y) from O3
DEFAULT_TARGET_M = (2.5, 0.7)   # well centre: highest point of the arc
DEFAULT_KNOTS = 6               # as the paper's Fig. 3 (an explicit --knots)
DEFAULT_MAX_DEVIATION_M = 0.002  # default: the fewest knots keeping the head within 2 mm of the arc
DEFAULT_DURATION_S = 10.0       # as the paper's Fig. 5


@dataclass(frozen=True)
class Arc:
    """Circular arc from ``start`` to ``target``, the target being the circle's highest point."""

    start: tuple[float, float]
    target: tuple[float, float]

    def __post_init__(self):
        (x0, y0), (x1, y1) = self.start, self.target
        for name, v in (("start", self.start), ("target", self.target)):
            if not all(math.isfinite(c) for c in v):
                raise WorkspaceError(f"{name} point {v} is not finite")
        dx, dy = x1 - x0, y1 - y0
        if dy <= 0:
            raise WorkspaceError(
                f"target ({x1:g}, {y1:g}) m must lie above the start ({x0:g}, {y0:g}) m: it is the "
                "highest point of the arc")
        if dy > abs(dx):
            raise WorkspaceError(
                f"target ({x1:g}, {y1:g}) m rises {dy:g} m over {abs(dx):g} m from the start: the "
                "rise must not exceed the horizontal distance, or the start lies on the lower "
                "half of the circle")

    @property
    def radius_m(self) -> float:
        (x0, y0), (x1, y1) = self.start, self.target
        return ((x1 - x0) ** 2 + (y1 - y0) ** 2) / (2.0 * (y1 - y0))

    @property
    def centre_m(self) -> tuple[float, float]:
        return self.target[0], self.target[1] - self.radius_m

    def y_of_x(self, x):
        cx, cy = self.centre_m
        r = self.radius_m
        return cy + np.sqrt(np.maximum(r * r - np.square(np.asarray(x) - cx), 0.0))

    def distance_from_arc_m(self, x, y):
        cx, cy = self.centre_m
        return np.hypot(np.asarray(x) - cx, np.asarray(y) - cy) - self.radius_m


def quintic_coefficients(q0, q1, w0, w1, c0, c1, T):
    """Coefficients a0..a5 of q(t) = sum a_k t^k on [0, T] with position q, velocity w and
    acceleration c given at both ends (paper eq 9, h = q1 - q0)."""
    h = q1 - q0
    return (
        q0,
        w0,
        c0 / 2.0,
        (20 * h - (8 * w1 + 12 * w0) * T - (3 * c0 - c1) * T ** 2) / (2 * T ** 3),
        (-30 * h + (14 * w1 + 16 * w0) * T + (3 * c0 - 2 * c1) * T ** 2) / (2 * T ** 4),
        (12 * h - 6 * (w1 + w0) * T + (c1 - c0) * T ** 2) / (2 * T ** 5),
    )


def heuristic_knot_rates(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The paper's heuristic: at each interior knot the mean of the two neighbouring segment
    slopes, or 0 where the slopes change sign (a zero slope counts as a change); 0 at both ends.
    Applied to positions it gives the knot velocities, applied to those the accelerations."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    slopes = np.diff(q) / np.diff(t)
    rates = np.zeros_like(q)
    left, right = slopes[:-1], slopes[1:]
    same_sign = left * right > 0
    rates[1:-1] = np.where(same_sign, 0.5 * (left + right), 0.0)
    return rates


@dataclass(frozen=True)
class PiecewiseQuintic:
    """Quintic segments through knots (t_k, q_k) with knot velocities w_k and accelerations c_k."""

    t: np.ndarray
    q: np.ndarray
    w: np.ndarray
    c: np.ndarray
    coeffs: np.ndarray = field(init=False, repr=False)  # (n_segments, 6)

    def __post_init__(self):
        rows = [quintic_coefficients(self.q[k], self.q[k + 1], self.w[k], self.w[k + 1],
                                     self.c[k], self.c[k + 1], self.t[k + 1] - self.t[k])
                for k in range(len(self.t) - 1)]
        object.__setattr__(self, "coeffs", np.array(rows, dtype=float))

    @classmethod
    def by_heuristic(cls, t, q) -> "PiecewiseQuintic":
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        w = heuristic_knot_rates(t, q)
        c = heuristic_knot_rates(t, w)
        return cls(t, q, w, c)

    def __call__(self, time, derivative: int = 0) -> np.ndarray:
        """Position (0), velocity (1) or acceleration (2) at ``time``; held constant outside."""
        time = np.asarray(time, dtype=float)
        tc = np.clip(time, self.t[0], self.t[-1])
        seg = np.clip(np.searchsorted(self.t, tc, side="right") - 1, 0, len(self.t) - 2)
        tau = tc - self.t[seg]
        a = self.coeffs[seg]
        if derivative == 0:
            out = a[..., 0] + tau * (a[..., 1] + tau * (a[..., 2] + tau * (
                a[..., 3] + tau * (a[..., 4] + tau * a[..., 5]))))
        elif derivative == 1:
            out = a[..., 1] + tau * (2 * a[..., 2] + tau * (3 * a[..., 3] + tau * (
                4 * a[..., 4] + tau * 5 * a[..., 5])))
            out = np.where((time < self.t[0]) | (time > self.t[-1]), 0.0, out)
        elif derivative == 2:
            out = 2 * a[..., 2] + tau * (6 * a[..., 3] + tau * (12 * a[..., 4] + tau * 20 * a[..., 5]))
            out = np.where((time < self.t[0]) | (time > self.t[-1]), 0.0, out)
        else:
            raise ValueError("derivative must be 0, 1 or 2")
        return out


@dataclass(frozen=True)
class ArcPlan:
    """A planned arc motion: knots and the per-cylinder quintic references (pin-to-pin lengths).

    ``round_trip`` plans forward (start -> target) over ``duration_s`` and back over the same
    time, like the paper's Fig. 3 / 21; knot times then run over 2 x duration_s.
    """

    arc: Arc
    knots_xy: np.ndarray          # (n, 2) clamp-head knots [m], in time order
    knot_times_s: np.ndarray      # (n,)
    lengths: dict[str, PiecewiseQuintic]
    kin: Kinematics
    duration_s: float
    round_trip: bool

    @property
    def end_time_s(self) -> float:
        return float(self.knot_times_s[-1])

    def length_m(self, cylinder, t, derivative=0):
        return self.lengths[cylinder](t, derivative)

    def rod_m(self, cylinder, t, derivative=0):
        """Rod position y = L - L_min [m] (or its derivatives), the controllers' reference."""
        v = self.lengths[cylinder](t, derivative)
        return v - self.kin.geo.min_length_m(cylinder) if derivative == 0 else v

    def head_xy(self, t):
        """Clamp-head point that forward kinematics gives back from the planned lengths."""
        return self.kin.forward(self.length_m("AC", t), self.length_m("DE", t))

    def sample(self, rate_hz: float) -> dict[str, np.ndarray]:
        """All planned signals at ``rate_hz`` from 0 to the end (SI units)."""
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ParameterError(f"sample rate = {rate_hz!r} Hz is not allowed; allowed: > 0")
        n = int(round(self.end_time_s * rate_hz)) + 1
        t = np.linspace(0.0, self.end_time_s, n)
        x, y = self.head_xy(t)
        out = {"t_s": t, "head_x_m": x, "head_y_m": y}
        for c in CYLINDERS:
            k = c.lower()
            out[f"{k}_length_m"] = self.length_m(c, t)
            out[f"{k}_rod_m"] = self.rod_m(c, t)
            out[f"{k}_velocity_m_s"] = self.length_m(c, t, 1)
            out[f"{k}_acceleration_m_s2"] = self.length_m(c, t, 2)
        return out

    def max_distance_from_arc_m(self, rate_hz: float = 1000.0) -> float:
        s = self.sample(rate_hz)
        return float(np.max(np.abs(self.arc.distance_from_arc_m(s["head_x_m"], s["head_y_m"]))))


def plan_arc(start=DEFAULT_START_M, target=DEFAULT_TARGET_M, knots: int | None = None,
             duration_s: float = DEFAULT_DURATION_S, *, round_trip: bool = False,
             kin: Kinematics | None = None,
             max_deviation_m: float = DEFAULT_MAX_DEVIATION_M) -> ArcPlan:
    """Plan the clamp-head arc from ``start`` to ``target`` (metres from O3, x forward, y up).

    ``knots`` fixes the knot count; without it, the smallest count (from 2 up) whose sampled
    clamp-head path (1 kHz) stays within ``max_deviation_m`` of the arc is taken. (The deviation
    is not monotonic in the count: 9 knots give 2.26 mm, 10 give 3.24 mm on the default arc.)"""
    if knots is None:
        return _plan_within(tuple(float(v) for v in start), tuple(float(v) for v in target),
                            duration_s, round_trip, kin, max_deviation_m)
    return _plan_arc(start, target, knots, duration_s, round_trip, kin)


MAX_KNOTS = 200


def _plan_within(start, target, duration_s, round_trip, kin, max_deviation_m) -> ArcPlan:
    if not (isinstance(max_deviation_m, (int, float)) and math.isfinite(max_deviation_m)
            and max_deviation_m > 0):
        raise ParameterError(f"max deviation = {max_deviation_m!r} m is not allowed; allowed: a "
                             "finite distance > 0")
    if kin is None:
        return _cached_plan_within(start, target, float(duration_s), bool(round_trip),
                                   float(max_deviation_m))
    return _search_knots(start, target, duration_s, round_trip, kin, max_deviation_m)


@lru_cache(maxsize=16)
def _cached_plan_within(start, target, duration_s, round_trip, max_deviation_m) -> ArcPlan:
    return _search_knots(start, target, duration_s, round_trip, None, max_deviation_m)


def _search_knots(start, target, duration_s, round_trip, kin, max_deviation_m) -> ArcPlan:
    for p in (start, target):
        (kin or kinematics()).inverse(*p)  # WorkspaceError / StrokeError naming the point
    best = None
    for n in range(2, MAX_KNOTS + 1):
        try:
            plan = _plan_arc(start, target, n, duration_s, round_trip, kin)
        except StrokeError:
            continue       # a coarse plan may overshoot a stroke between knots
        dev = plan.max_distance_from_arc_m()
        if dev <= max_deviation_m:
            return plan
        best = min(best or (math.inf, n), (dev, n))
    raise ParameterError(
        f"no knot count up to {MAX_KNOTS} keeps the clamp head within "
        f"{max_deviation_m * 1e3:g} mm of the arc (best: {best[0] * 1e3:.3g} mm with {best[1]} "
        "knots); allowed: a larger max deviation")


def _plan_arc(start, target, knots, duration_s, round_trip, kin) -> ArcPlan:
    kin = kin or kinematics()
    if isinstance(knots, bool) or not isinstance(knots, (int, np.integer)) or not 2 <= knots <= 1000:
        raise ParameterError(f"knots = {knots!r} is not allowed; allowed: an integer 2..1000")
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
        raise ParameterError(f"duration = {duration_s!r} s is not allowed; allowed: a finite "
                             "time > 0 s")
    start = tuple(float(v) for v in start)
    target = tuple(float(v) for v in target)
    for name, p in (("start", start), ("target", target)):
        kin.inverse(*p)  # WorkspaceError / StrokeError naming the point
    arc = Arc(start, target)
    xs = np.linspace(start[0], target[0], knots)
    ys = arc.y_of_x(xs)
    ys[0], ys[-1] = start[1], target[1]  # exactly on the given points (no sqrt round-off)
    pts = np.column_stack([xs, ys])
    times = np.linspace(0.0, duration_s, knots)
    if round_trip:
        pts = np.vstack([pts, pts[-2::-1]])
        times = np.concatenate([times, duration_s + times[1:]])
    lengths = np.array([kin.inverse(x, y) for x, y in pts])
    plan = ArcPlan(arc=arc, knots_xy=pts, knot_times_s=times,
                   lengths={c: PiecewiseQuintic.by_heuristic(times, lengths[:, k])
                            for k, c in enumerate(CYLINDERS)},
                   kin=kin, duration_s=float(duration_s), round_trip=round_trip)
    _check_plan_within_strokes(plan)
    return plan


def _check_plan_within_strokes(plan: ArcPlan, rate_hz: float = 500.0) -> None:
    """The quintics may overshoot between knots: check the whole sampled path against strokes."""
    t = np.linspace(0.0, plan.end_time_s, int(plan.end_time_s * rate_hz) + 2)
    for c in CYLINDERS:
        lengths = plan.length_m(c, t)
        lo = plan.kin.geo.min_length_m(c)
        hi = lo + plan.kin.geo.stroke_m(c)
        bad = np.flatnonzero((lengths < lo - 1e-9) | (lengths > hi + 1e-9))
        if bad.size:
            k = bad[0]
            x, y = plan.head_xy(t[k])
            raise StrokeError(
                f"planned path at t = {t[k]:.3f} s, point ({float(x):.3f}, {float(y):.3f}) m needs "
                f"cylinder {c} length {lengths[k]:.4f} m, outside its stroke [{lo:.3f}, {hi:.3f}] m")
