"""The valve-cylinder's velocity gain b [V/s per V] as the built-ins' feed-forward and observers
use it (rnmujoco.control.design states the physics):

* ``gain_model = "nominal"``: b = scale Kf Ka Ksv / A1, both directions;
* ``gain_model = "load"`` (model-assisted): b by direction at the load pressure F / A1 =
  P1 - R P2 from the measured chamber pressures of the tick's signals, low-passed (time
  constant ``load_filter_s``) so that the gain follows the load, which changes over seconds,
  and not the oil spring's ringing (unfiltered, the gain modulates u at the hydraulic mode and
  the loop rings: 46 mm/s on the arc at omega_o 15 rad/s), times the same scale.

``set_velocity_gain`` fills a controller's parameter row; ``update_load`` runs once per tick,
``velocity_gain`` gives b for a direction.
"""

from __future__ import annotations

import math

from numba import njit

from rnmujoco.control.controllers.layout import (
    C_AR,
    C_BNOM,
    C_BZERO,
    C_GLOAD,
    C_LOADF,
    C_PS,
    C_PT,
    G_FA,
    G_STARTED,
)
from rnmujoco.control.design import (
    load_velocity_gain,
    nominal_velocity_gain_per_V,
    zero_load_velocity_gain_per_V,
)
from rnmujoco.control.signals import SIG_P1, SIG_P2
from rnmujoco.params import HydraulicParams

__all__ = ["set_velocity_gain", "update_load", "velocity_gain", "GAIN_MODELS"]

GAIN_MODELS = ("nominal", "load")


def set_velocity_gain(cp, h: HydraulicParams, scale: float, gain_model: str,
                      load_filter_s: float) -> None:
    """The velocity-gain model's slots of the parameter row ``cp``."""
    cp[C_BNOM] = scale * nominal_velocity_gain_per_V(h)
    cp[C_GLOAD] = 1.0 if gain_model == "load" else 0.0
    cp[C_BZERO] = scale * zero_load_velocity_gain_per_V(h)
    cp[C_PS], cp[C_PT], cp[C_AR] = h.supply_pressure_Pa, h.tank_pressure_Pa, h.area_ratio
    cp[C_LOADF] = load_filter_s


@njit(cache=True, inline="always")
def update_load(cp, cs, sig, dt):
    """Low-pass the measured load pressure P1 - R P2 (the load model only; it starts at the
    first tick's value)."""
    if cp[C_GLOAD] == 0.0:
        return
    pl = sig[SIG_P1] - cp[C_AR] * sig[SIG_P2]
    if cs[G_STARTED] == 0.0:
        cs[G_FA] = pl
        cs[G_STARTED] = 1.0
    elif cp[C_LOADF] > 0.0:
        cs[G_FA] += (pl - cs[G_FA]) * (1.0 - math.exp(-dt / cp[C_LOADF]))
    else:
        cs[G_FA] = pl


@njit(cache=True, inline="always")
def velocity_gain(cp, cs, sign):
    """b [V/s per V] for a command of sign ``sign`` (>= 0: extending)."""
    if cp[C_GLOAD] == 0.0:
        return cp[C_BNOM]
    return load_velocity_gain(cp[C_BZERO], cp[C_PS], cp[C_PT], cp[C_AR], cs[G_FA], sign)
