"""A sliding-mode position controller for one cylinder, written against rnmujoco's controller
protocol (reset + __call__), as an example of bringing your own controller.

Sliding surface s = lambda e + de/dt on the transducer-voltage error e = Kf (r - y); the
command is an equivalent (proportional) part plus a switching part smoothed by a boundary
layer, u = k_p s + k_s sat(s / phi), clipped to the valve's +-333.3 V. The error rate comes
from a first-order filtered difference, so the derivative of a noisy measurement stays bounded.

Use it anywhere a controller name goes:

    rnmujoco compare --case arc --controllers pid,examples/sliding_mode.py:SlidingMode
    rnmujoco tune --controller examples/sliding_mode.py:SlidingMode --budget 60
"""

from __future__ import annotations

import math


class SlidingMode:
    name = "sliding-mode"
    output_limit_V = 333.333
    # defaults of the [plugins.sliding-mode] table of a parameters file: tuned with the four
    # built-ins' effort and plant set (rnmujoco tune --controller examples/sliding_mode.py:
    # SlidingMode --case arc-robust --budget 120 --restarts 3 --seed 0: mean J 29,292 -> 706.6,
    # restarts 746.5 / 714.8 / 706.6), from the previous round's arc-loads tuning (lam 166.3,
    # kp 0.488, ks 2.55, phi 0.783; itself from lam 20, kp 4, ks 20, phi 2). It feeds no
    # reference velocity forward, so it lags where the engineered controllers do not
    parameters = {"lam_1_s": 145.14994293943857, "kp_V_per_V": 0.210158962096139,
                  "ks_V": 0.6293968137676624, "phi_V": 0.43437418138481915,
                  "rate_filter_s": 0.005}
    # for `rnmujoco tune`: (low, high, scale)
    search_space = {"lam_1_s": (1.0, 200.0, "log"), "kp_V_per_V": (0.1, 100.0, "log"),
                    "ks_V": (0.1, 300.0, "log"), "phi_V": (0.05, 20.0, "log")}

    def __init__(self, cylinder: str, params):
        self.cylinder = cylinder
        v = params.plugin(self.name, self.parameters)
        self.lam, self.kp, self.ks = v["lam_1_s"], v["kp_V_per_V"], v["ks_V"]
        self.phi, self.tf = v["phi_V"], v["rate_filter_s"]
        self.kf = params.hydraulics.transducer_gain_V_m     # V/m, as the built-ins use
        self.reset(0.0)

    def reset(self, measured_m: float) -> None:
        self.e_prev = None
        self.de = 0.0

    def __call__(self, reference_m: float, measured_m: float, dt_s: float) -> float:
        e = self.kf * (reference_m - measured_m)
        if self.e_prev is not None:
            a = dt_s / (self.tf + dt_s)
            self.de += a * ((e - self.e_prev) / dt_s - self.de)
        self.e_prev = e
        s = self.lam * e + self.de
        u = self.kp * s + self.ks * max(-1.0, min(1.0, s / self.phi))
        return max(-self.output_limit_V, min(self.output_limit_V, u))


class PythonPID:
    """The built-in PID's law written in Python (derivative on the filtered measurement,
    clamped integral; no velocity feed-forward: the published PID), with the built-in's arm
    gains: `make bench` compares its cost per
    physics step with the compiled PID's."""

    name = "python-pid"

    def __init__(self, cylinder: str, params):
        c = params.controller("pid")
        self.kp, self.ki, self.kd = c.kp, c.ki, c.kd
        self.tf, self.umax = c.derivative_filter_s, c.output_limit_V
        self.kf = params.hydraulics.transducer_gain_V_m
        self.reset(0.0)

    def reset(self, measured_m: float) -> None:
        self.i = 0.0
        self.yf = None

    def __call__(self, reference_m: float, measured_m: float, dt_s: float) -> float:
        e = self.kf * (reference_m - measured_m)
        y = self.kf * measured_m
        if self.yf is None:
            self.yf = y
        yf = self.yf + dt_s / (self.tf + dt_s) * (y - self.yf)
        d = -self.kd * (yf - self.yf) / dt_s
        self.yf = yf
        self.i = max(-self.umax, min(self.umax, self.i + self.ki * e * dt_s))
        u = self.kp * e + self.i + d
        return max(-self.umax, min(self.umax, u)) if math.isfinite(u) else u


class PythonPIDSignals(PythonPID):
    """The same law called with the whole tick's record (``signals = True``): `make bench`
    compares the two call forms' cost per tick."""

    name = "python-pid-signals"
    signals = True

    def __call__(self, sig) -> float:
        return PythonPID.__call__(self, sig.reference_m, sig.measured_m, sig.dt_s)


class PythonPIDBoth:
    """The same law for both cylinders in one object (``cylinders = "both"``)."""

    name = "python-pid-both"
    cylinders = "both"

    def __init__(self, cylinders, params):
        self.laws = {c: PythonPID(c, params) for c in cylinders}

    def reset(self, measured: dict) -> None:
        for c, law in self.laws.items():
            law.reset(measured[c])

    def __call__(self, sig: dict) -> dict:
        return {c: law(sig[c].reference_m, sig[c].measured_m, sig[c].dt_s)
                for c, law in self.laws.items()}
