"""The one entry into the compiled controllers: a kind code picks the step function."""

from __future__ import annotations

from numba import njit

from rnmujoco.control.controllers.adrc import adrc_step
from rnmujoco.control.controllers.layout import KIND_EXTERNAL, KIND_FUZZY_PID, X_U
from rnmujoco.control.controllers.pid import pid_step


@njit(cache=True)
def controller_step(kind, cp, cs, g3, g3n, g2, g2n, ref_m, y_m, dt):
    if kind == KIND_EXTERNAL:
        return cs[X_U]
    if kind <= KIND_FUZZY_PID:
        return pid_step(kind, cp, cs, g2, g2n, ref_m, y_m, dt)
    return adrc_step(kind, cp, cs, g3, g3n, ref_m, y_m, dt)
