"""A controller for both cylinders at once (``cylinders = "both"``): cross-coupled contour
control of the clamp head on top of each cylinder's pressure-feedback law.

What the arm must track is the clamp head's path, not each rod on its own. With e = (e_AC,
e_DE) the rods' errors [m] and J the arm's Jacobian d(head x, z)/d(rods) at the reference
(paper eqs 1-4, ``rnmujoco.physics.kinematics``), the head's error is J e. Each cylinder runs
its own law (``pressure_feedback.PressureFeedbackLaw``: PI + velocity feed-forward + dynamic
pressure feedback) and both add the head error fed back through J^T (the cross-coupled control
of multi-axis contouring, Koren 1980):

    u = u_own + w Kp Kf C e,   C = J^T J / trace(J^T J)

so that an error of one rod that moves the head off the path is corrected by both cylinders
(C's off-diagonal terms), one that moves it along the path less. C is dimensionless; the
``contour_weight`` w = 0 gives the decentralised law back. J changes slowly along the arc and
costs about 0.3 ms to evaluate in Python: it is refreshed every ``jacobian_period_s``.

On a bench run (one cylinder) there is no head: the law is the cylinder's own.

    rnmujoco compare --case arc --controllers pid,examples/two_cylinder.py:CrossCoupled
    rnmujoco tune --controller examples/two_cylinder.py:CrossCoupled --budget 60
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))   # its sibling, pressure_feedback.py
from pressure_feedback import DEFAULTS, SEARCH_SPACE, TUNED, PressureFeedbackLaw  # noqa: E402

JACOBIAN_STEP_M = 1e-4       # central differences of the head position over the rods

#: the start: the tuned single-cylinder law (pressure_feedback.TUNED) with a contour weight of
#: 0.3 (mean J 177.4 over arc-robust: the soft plant rings at that weight with these gains)
START = {**DEFAULTS, **TUNED, "contour_weight": 0.3, "jacobian_period_s": 0.05}
#: the values in use, tuned with the other controllers' effort and plant set: rnmujoco tune
#: --controller examples/two_cylinder.py:CrossCoupled --case arc-robust --budget 120
#: --restarts 3 --seed 0 (mean J 177.4 -> 40.07; per restart 44.99, 40.07, 41.47). The
#: decentralised law (contour_weight 0, pressure_feedback.TUNED) has J 38.85: the contour
#: coupling does not pay on this arc (docs/tuning.md)
CROSS_TUNED = {"loop_gain_1_s": 12.425426742467693, "integral_time_s": 0.5660101157295042,
               "contour_weight": 0.6287620375065093}


class CrossCoupled:
    """One object for both cylinders: called with {"AC": sig, "DE": sig}, returns both
    commands."""

    name = "cross-coupled"
    cylinders = "both"           # made once per run: CrossCoupled(("AC", "DE"), params)
    output_limit_V = 333.333
    parameters = {**START, **CROSS_TUNED}   # [plugins.cross-coupled] overrides any
    search_space = {**SEARCH_SPACE, "contour_weight": (0.0, 2.0, "linear")}

    def __init__(self, cylinders: tuple[str, ...], params):
        self.cyls = tuple(cylinders)
        v = params.plugin(self.name, self.parameters)
        self.laws = {c: PressureFeedbackLaw(v, params.hydraulics) for c in self.cyls}
        self.kf = params.hydraulics.transducer_gain_V_m
        self.w = v["contour_weight"]
        self.period = v["jacobian_period_s"]
        self.arm = set(self.cyls) == {"AC", "DE"}
        if self.arm:
            from rnmujoco.physics.kinematics import kinematics
            self.kin = kinematics()
        self.reset({c: 0.0 for c in self.cyls})

    def reset(self, measured_m: dict) -> None:
        for law in self.laws.values():
            law.reset()
        self.c = None
        self.t_c = -np.inf

    def _coupling(self, r_ac: float, r_de: float) -> np.ndarray:
        """C = J^T J / trace(J^T J) at the reference rods."""
        kin, h = self.kin, JACOBIAN_STEP_M
        head = lambda a, d: np.array(kin.forward(*kin.lengths_from_rods(a, d)), float)  # noqa: E731
        j = np.column_stack([(head(r_ac + h, r_de) - head(r_ac - h, r_de)) / (2 * h),
                             (head(r_ac, r_de + h) - head(r_ac, r_de - h)) / (2 * h)])
        jtj = j.T @ j
        return jtj / np.trace(jtj)

    def __call__(self, sig: dict) -> dict:
        u = {c: self.laws[c](sig[c]) for c in self.cyls}
        if not self.arm or self.w == 0.0:
            return u
        a, d = sig["AC"], sig["DE"]
        if a.t_s - self.t_c >= self.period - 1e-12:
            self.c = self._coupling(a.reference_m, d.reference_m)
            self.t_c = a.t_s
        e = np.array([a.reference_m - a.measured_m, d.reference_m - d.measured_m])
        du = self.c @ e
        for k, c in enumerate(("AC", "DE")):
            law = self.laws[c]
            u[c] = max(-law.u_max, min(law.u_max, u[c] + self.w * law.kp * self.kf * du[k]))
        return u
