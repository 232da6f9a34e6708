"""Cylinder seal friction: a Stribeck curve whose Coulomb and break-away levels rise with the
pressures the seals hold (``[friction]``; docs/hydraulics.md).

While sliding, friction falls from the break-away to the Coulomb level and adds a viscous part,
F = -[Fc + (Fs - Fc) exp(-(v/vs)^2)] sign(v) - Bv v. The levels follow the seal makers'
friction formulas, a compression part plus a pressure part (pressure x projected seal area x
friction coefficient): Fc = Fc0 + a_piston |P1 - P2| + a_rod P2 (the piston seal is loaded by the
pressure difference across it, the rod seal by the rod chamber's pressure), Fs = Fs0 + (Fs0/Fc0)
(Fc - Fc0). In MuJoCo: the break-away level is the dry-friction constraint (``frictionloss``,
exact stiction), rewritten after every step from the new pressures (it acts in the next one);
the fall to Coulomb friction is an added force, the viscous part MuJoCo damping.
"""

from __future__ import annotations

import math

from numba import njit

from rnmujoco.physics.hydraulics import H_FC, H_FPP, H_FPR, H_FS, H_FSR

__all__ = ["seal_friction_levels", "stribeck_extra_force"]


@njit(cache=True, inline="always")
def seal_friction_levels(hp, p1, p2):
    """(Coulomb, break-away) friction [N] of the seals at chamber pressures P1, P2 (gauge)."""
    pressure_part = hp[H_FPP] * abs(p1 - p2) + hp[H_FPR] * max(p2, 0.0)
    return hp[H_FC] + pressure_part, hp[H_FS] + hp[H_FSR] * pressure_part


@njit(cache=True)
def stribeck_extra_force(fc, fs, vs, v):
    """The part of the Stribeck curve that MuJoCo's dry-friction constraint (magnitude = the
    break-away force) does not give: while sliding at v the friction falls to the Coulomb level,
    so this adds (Fs - Fc)(1 - exp(-(v/vs)^2)) along the motion (tanh(v / 0.1 mm/s): a smooth
    sign)."""
    x = v / vs
    # (in double precision exp(-x^2) is nothing beside 1 above |x| = 6.1 and tanh is 1 above
    # 19.1: the same numbers without the two transcendental calls of most steps)
    fade = 1.0 if x * x > 38.0 else 1.0 - math.exp(-x * x)
    z = v / 1e-4
    sign = (1.0 if z > 0.0 else -1.0) if abs(z) > 19.5 else math.tanh(z)
    return (fs - fc) * fade * sign


def seal_levels_N(hp_row, p1_Pa: float, p2_Pa: float) -> tuple[float, float]:
    """:func:`seal_friction_levels` for Python callers (capacity, docs)."""
    fc, fs = seal_friction_levels(hp_row, float(p1_Pa), float(p2_Pa))
    return float(fc), float(fs)
