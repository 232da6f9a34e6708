"""ADRC (paper eqs 19-28): double tracking differentiator, fourth-order ESO, linear state error
feedback and disturbance compensation. All signals in transducer volts (y_V = Kf y).

* TD (eqs 19-20): v1(k+1) = v1(k) + h v2(k), v2(k+1) = v2(k) + h fhan(v1 - v0, v2, r0, h0)
  (the extracted eq 19's "v1(k+1) = v1(k+1) + ..." is read as v1(k) + ...). ``fhan`` is Han's
  time-optimal synthesis function; it carries the minus sign of negative feedback (the printed
  eq 20 drops it) and sign(y) in a = x2 + (a0 - d)/2 sign(y). A second TD on v2 gives v3.
* ESO (eq 25), the plant modelled as y''' = f + b0 u with f the total disturbance:
  e = z1 - y; z1 += h (z2 - b1 e); z2 += h (z3 - b2 e); z3 += h (z4 - b3 e + b0 u); z4 -= h b4 e,
  gains from (s + w_o)^4 (eq 26): b1..b4 = 4 w_o, 6 w_o^2, 4 w_o^3, w_o^4. The u fed to the ESO is
  the command actually applied (after saturation), so z4 does not absorb the limiter. The Euler
  update is stable only for h w_o < 2; we refuse h w_o >= 1.5.
* LSEF (eq 27): u0 = l1 e1 + l2 e2 + l3 e3, ei = vi - zi, with l1..l3 = w_c^3/b0, 3 w_c^2/b0,
  3 w_c/b0 (closed-loop poles at -w_c when the ESO is exact).
* Compensation (eq 28): u = u0 - z4/b0, clipped to +-output_limit_V.
* Optional start-jump fix (the paper's Fig. 22 suggestion): an output limit ramping from 0 to
  the full limit over ``start_ramp_s`` and a first-order output filter; the ESO sees the result.

The arithmetic is compiled (:func:`rnmujoco.kernels.adrc_step`); the classes here hold
parameters and state rows.
"""

from __future__ import annotations

import numpy as np

from .. import kernels as K
from ..errors import ParameterError
from ..params import ADRCParams
from .base import Controller

__all__ = ["fhan", "TrackingDifferentiator", "ExtendedStateObserver", "ADRC", "eso_gains"]

fhan = K.fhan


class TrackingDifferentiator:
    """Discrete second-order TD: v1 tracks the input, v2 is its derivative."""

    def __init__(self, r0: float, h0: float):
        self.r0, self.h0 = float(r0), float(h0)
        self.state = np.zeros(2)

    def reset(self, v1: float = 0.0, v2: float = 0.0) -> None:
        self.state[:] = v1, v2

    v1 = property(lambda self: float(self.state[0]))
    v2 = property(lambda self: float(self.state[1]))

    def __call__(self, v0: float, h: float) -> tuple[float, float]:
        K.td_step(self.state, 0, self.r0, self.h0, float(v0), float(h))
        return self.v1, self.v2


def eso_gains(omega_o: float) -> tuple[float, float, float, float]:
    """Coefficients of (s + w_o)^4 = s^4 + b1 s^3 + b2 s^2 + b3 s + b4 (eq 26)."""
    w = omega_o
    return 4.0 * w, 6.0 * w * w, 4.0 * w ** 3, w ** 4


def check_eso_step(omega_o: float, h: float) -> None:
    if h * omega_o >= 1.5:
        raise ParameterError(
            f"ESO bandwidth omega_o = {omega_o:g} rad/s with control period {h:g} s gives "
            f"h*omega_o = {h * omega_o:.2f}; allowed: < 1.5 (the Euler ESO diverges at 2)")


class ExtendedStateObserver:
    """Fourth-order linear ESO of eq 25 (Euler form)."""

    def __init__(self, omega_o: float, b0: float):
        self.omega_o = float(omega_o)
        self.b0 = float(b0)
        self.beta = eso_gains(self.omega_o)
        self.z = np.zeros(4)
        self.reset()

    def reset(self, y: float = 0.0) -> None:
        self.z[:] = y, 0.0, 0.0, 0.0

    z1 = property(lambda self: float(self.z[0]))
    z2 = property(lambda self: float(self.z[1]))
    z3 = property(lambda self: float(self.z[2]))
    z4 = property(lambda self: float(self.z[3]))

    def check_step(self, h: float) -> None:
        check_eso_step(self.omega_o, h)

    def __call__(self, y: float, u: float, h: float) -> None:
        K.eso_step(self.z, 0, *self.beta, self.b0, float(y), float(u), float(h))


class ADRC(Controller):
    name = "adrc"
    kind = K.ADRC
    term_index = {"v1": K.A_V1, "v2": K.A_V2, "v3": K.A_W2, "z1": K.A_Z1, "z2": K.A_Z2,
                  "z3": K.A_Z3, "z4": K.A_Z4, "u0": K.A_U0, "du": K.A_DU, "u": K.A_U}

    def __init__(self, p: ADRCParams, transducer_gain_V_m: float):
        super().__init__(transducer_gain_V_m, p.output_limit_V)
        self.params = p
        wc, b0 = p.omega_c_rad_s, p.b0
        cp = self.cp
        cp[[K.C_R0, K.C_H0, K.C_R02]] = p.td_r0, p.td_h0, p.td2_r0
        cp[[K.C_B1, K.C_B2, K.C_B3, K.C_B4]] = eso_gains(p.omega_o_rad_s)
        cp[K.C_B0] = b0
        cp[[K.C_L1, K.C_L2, K.C_L3]] = wc ** 3 / b0, 3.0 * wc ** 2 / b0, 3.0 * wc / b0
        cp[[K.C_FILT, K.C_RAMP]] = p.output_filter_s, p.start_ramp_s
        self.reset()

    def check_dt(self, dt_s: float) -> None:
        if dt_s != self._checked_dt:
            self._check_dt(dt_s)
            check_eso_step(self.params.omega_o_rad_s, dt_s)
            self._checked_dt = dt_s

    def reset(self, measured_m: float = 0.0) -> None:
        """TD at the measurement at rest, ESO z1 at the measurement, everything else 0."""
        o = self.cs[K.A_O]
        self.cs[:] = 0.0
        y = self.kf * measured_m
        self.cs[K.A_V1] = y
        self.cs[K.A_Z1] = y
        self.cs[K.A_O] = o
