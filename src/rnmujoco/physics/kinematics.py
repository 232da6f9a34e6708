"""Forward and inverse kinematics of the arm (paper eqs 1-6), from the MJCF geometry.

Angles: ``theta1`` is the big arm's angle from the horizontal +x axis, ``theta2`` the small arm's
angle relative to the big arm (both counter-clockwise in the x-z plane, the MJCF hinge angles).
The small arm's absolute angle is psi = theta1 + theta2, and O1 = O3 + L1 (cos theta1, sin theta1)
+ L2 (cos psi, sin psi). The paper writes x = L1 cos th1 - L2 cos(th1 + th2'), y = L1 sin th1 +
L2 sin(th1 + th2'): the same point with its th2' = pi - 2 theta1 - theta2.

Cylinder lengths follow from the law of cosines in triangle A-O3-C (angle g1 at O3) and D-O2-E
(angle g2 at O2): L^2 = a^2 + b^2 - 2 a b cos g. The extracted paper eq 5 shows a sine inside the
root; it is a cosine (docs/model.md). Each triangle angle keeps one sign over the stroke; that sign
(the "branch") is read from the model's home pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from rnmujoco.errors import StrokeError, WorkspaceError
from rnmujoco.physics.model import ArmGeometry, arm_geometry

__all__ = ["Kinematics", "kinematics"]

_STROKE_TOL_M = 1e-9


@dataclass(frozen=True)
class Kinematics:
    geo: ArmGeometry
    ac_branch: float   # sign of the triangle angle at O3 (A-O3-C) over the stroke
    de_branch: float   # sign of the triangle angle at O2 (D-O2-E)
    elbow: float       # sign of theta2 (elbow branch of the two-link inverse)

    # --- angles <-> cylinder lengths ------------------------------------------------------
    def _gamma_ac(self, theta1):
        return theta1 + self.geo.C.phi - self.geo.A.phi

    def _gamma_de(self, theta2):
        return theta2 + self.geo.E.phi - self.geo.D.phi

    def lengths_from_angles(self, theta1, theta2):
        """Pin-to-pin cylinder lengths (L_AC, L_DE) [m] of joint angles [rad]."""
        g = self.geo
        l_ac = np.sqrt(g.A.r ** 2 + g.C.r ** 2 - 2 * g.A.r * g.C.r * np.cos(self._gamma_ac(theta1)))
        l_de = np.sqrt(g.D.r ** 2 + g.E.r ** 2 - 2 * g.D.r * g.E.r * np.cos(self._gamma_de(theta2)))
        return l_ac, l_de

    def angles_from_lengths(self, l_ac, l_de):
        """Joint angles (theta1, theta2) [rad] of pin-to-pin cylinder lengths [m]."""
        g = self.geo
        c1 = (g.A.r ** 2 + g.C.r ** 2 - np.square(l_ac)) / (2 * g.A.r * g.C.r)
        c2 = (g.D.r ** 2 + g.E.r ** 2 - np.square(l_de)) / (2 * g.D.r * g.E.r)
        if np.any(np.abs(c1) > 1) or np.any(np.abs(c2) > 1):
            raise StrokeError("cylinder length outside the triangle its pins can form")
        theta1 = self.ac_branch * np.arccos(c1) - g.C.phi + g.A.phi
        theta2 = self.de_branch * np.arccos(c2) - g.E.phi + g.D.phi
        return theta1, theta2

    # --- angles <-> clamp-head point O1 ---------------------------------------------------
    def point_from_angles(self, theta1, theta2):
        """O1 (x, z) [m] relative to O3."""
        g = self.geo
        psi = theta1 + theta2
        x = g.big_arm_m * np.cos(theta1) + g.small_arm_m * np.cos(psi)
        z = g.big_arm_m * np.sin(theta1) + g.small_arm_m * np.sin(psi)
        return x, z

    def angles_from_point(self, x: float, z: float) -> tuple[float, float]:
        """Two-link inverse: joint angles [rad] placing O1 at (x, z) [m]; WorkspaceError if the
        point is out of reach."""
        g = self.geo
        r = math.hypot(x, z)
        if not (math.isfinite(x) and math.isfinite(z)):
            raise WorkspaceError(f"point ({x}, {z}) m is not finite")
        reach, inner = g.big_arm_m + g.small_arm_m, abs(g.big_arm_m - g.small_arm_m)
        if r > reach or r < inner:
            raise WorkspaceError(
                f"point ({x:.3f}, {z:.3f}) m is outside the workspace: its distance {r:.3f} m from "
                f"O3 is outside [{inner:.3f}, {reach:.3f}] m (|L1 - L2|, L1 + L2)")
        c2 = (r * r - g.big_arm_m ** 2 - g.small_arm_m ** 2) / (2 * g.big_arm_m * g.small_arm_m)
        theta2 = self.elbow * math.acos(max(-1.0, min(1.0, c2)))
        theta1 = math.atan2(z, x) - math.atan2(g.small_arm_m * math.sin(theta2),
                                               g.big_arm_m + g.small_arm_m * math.cos(theta2))
        return theta1, theta2

    # --- the two together -------------------------------------------------------------------
    def forward(self, l_ac, l_de):
        """Clamp-head point O1 (x, z) [m] from pin-to-pin cylinder lengths [m] (paper eqs 1-4)."""
        return self.point_from_angles(*self.angles_from_lengths(l_ac, l_de))

    def inverse(self, x: float, z: float, *, check_stroke: bool = True) -> tuple[float, float]:
        """Pin-to-pin cylinder lengths (L_AC, L_DE) [m] placing O1 at (x, z) [m] (eqs 5-6).
        Raises WorkspaceError out of reach, StrokeError if a length leaves its stroke."""
        t1, t2 = self.angles_from_point(x, z)
        l_ac, l_de = (float(v) for v in self.lengths_from_angles(t1, t2))
        if check_stroke:
            self.check_stroke("AC", l_ac, (x, z))
            self.check_stroke("DE", l_de, (x, z))
        return l_ac, l_de

    def check_stroke(self, cylinder: str, length_m: float, point=None) -> None:
        lo = self.geo.min_length_m(cylinder)
        hi = lo + self.geo.stroke_m(cylinder)
        if not (lo - _STROKE_TOL_M <= length_m <= hi + _STROKE_TOL_M):
            at = f"point ({point[0]:.3f}, {point[1]:.3f}) m needs " if point is not None else ""
            rod = (length_m - lo) * 1e3
            raise StrokeError(
                f"{at}cylinder {cylinder} length {length_m:.4f} m (rod position {rod:.1f} mm), "
                f"outside its stroke [{lo:.3f}, {hi:.3f}] m (0 to {(hi - lo) * 1e3:.0f} mm)")

    # --- rod positions (0 = fully retracted), the controllers' coordinate --------------------
    def lengths_from_rods(self, y_ac, y_de):
        return y_ac + self.geo.ac_min_m, y_de + self.geo.de_min_m


def _branches(geo: ArmGeometry, home_qpos: np.ndarray) -> tuple[float, float, float]:
    t1, t2 = float(home_qpos[0]), float(home_qpos[1])
    kin = Kinematics(geo, 1.0, 1.0, 1.0)
    s_ac = math.copysign(1.0, math.sin(kin._gamma_ac(t1)))
    s_de = math.copysign(1.0, math.sin(kin._gamma_de(t2)))
    return s_ac, s_de, math.copysign(1.0, t2)


@lru_cache(maxsize=1)
def kinematics() -> Kinematics:
    """Kinematics of ``models/roughneck.xml`` (branches taken from its ``home`` keyframe)."""
    from rnmujoco.physics.model import ARM_XML, _compiled
    m = _compiled(str(ARM_XML))
    geo = arm_geometry()
    kin = Kinematics(geo, *_branches(geo, m.key("home").qpos))
    _check_monotonic(kin)
    return kin


def _check_monotonic(kin: Kinematics) -> None:
    """Each cylinder's full stroke must map to one branch of its triangle (no dead centre)."""
    g = kin.geo
    for name, a, b, lo, stroke in (("AC", g.A.r, g.C.r, g.ac_min_m, g.ac_stroke_m),
                                   ("DE", g.D.r, g.E.r, g.de_min_m, g.de_stroke_m)):
        if not (abs(a - b) < lo and lo + stroke < a + b):
            raise ValueError(f"roughneck.xml: cylinder {name} stroke passes a dead centre")
