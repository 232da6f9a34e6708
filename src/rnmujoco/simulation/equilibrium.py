"""The plant's physics step split where the closed loop splits it, and the hydraulic
equilibrium that holds a plant at rest: what the linearisation (:mod:`rnmujoco.analysis.
linearize`) differentiates about, and what a hold run starts its controllers at (a machine
that has been holding a pose: :class:`rnmujoco.simulation.loop.ClosedLoop`'s
``initial_command_V``)."""

from __future__ import annotations

import mujoco
import numpy as np

from rnmujoco.physics import hydraulics as _hyd
from rnmujoco.physics.hydraulics import ODE_STATE_SLOTS, S_P1, S_P2

__all__ = ["holding_equilibrium", "moving_equilibrium", "slots_of", "state_slot_names"]


def slots_of(plant) -> tuple[int, ...]:
    """The hydraulic ODE state slots of ``plant``'s cylinders: :data:`ODE_STATE_SLOTS` and,
    with counterbalance valves, their line pressures and poppet openings
    (:func:`rnmujoco.physics.hydraulics.ode_state_slots`)."""
    extra = tuple(s for s in _hyd.ode_state_slots(plant.hp[0]) if s not in _hyd.ODE_STATE_SLOTS)
    return tuple(ODE_STATE_SLOTS) + extra


def state_slot_names(slots=None) -> tuple[str, ...]:
    """The names of the hydraulic ODE state slots (``S_P1`` -> ``P1``), in slot order."""
    by_index = {v: k for k, v in vars(_hyd).items() if k.startswith("S_") and isinstance(v, int)}
    return tuple(by_index[s][2:] for s in (ODE_STATE_SLOTS if slots is None else slots))


_PRESSURE_SLOTS = (S_P1, S_P2, _hyd.S_PA, _hyd.S_PB)


def _slot_scales(hp: np.ndarray, hs: np.ndarray, slots=None) -> np.ndarray:
    """A typical magnitude per ODE slot, for finite-difference steps and the equilibrium
    solve: pressures by the supply pressure, the spool current by its limit, a hose wall's
    lagging volume by its value at supply pressure, any other slot by its own value (at least
    1)."""
    out = []
    for s in (ODE_STATE_SLOTS if slots is None else slots):
        if s in _PRESSURE_SLOTS:
            out.append(hp[_hyd.H_PS])
        elif s == _hyd.S_I:
            out.append(hp[_hyd.H_IMAX])
        elif s in (_hyd.S_VDA, _hyd.S_VDB):      # a hose wall's lagging volume at supply
            out.append(hp[_hyd.H_ZC] * hp[_hyd.H_PS])
        else:
            out.append(max(abs(hs[s]), 1.0))
    return np.array(out)


# ---------------------------------------------------------------- the plant's step, by parts
class _StepParts:
    """The physics step of a plant split where the closed loop splits it: the mechanical state
    x = (qpos tangent, qvel), the hydraulic ODE states h (cylinder-major), the valve commands u.
    Every call leaves the plant's MjData and hydraulic rows as they were."""

    def __init__(self, plant):
        self.p = plant
        self.m, self.d = plant.m, plant.d
        self.nv = self.m.nv
        self.nc = len(plant.cylinders)
        self.slots = np.array(slots_of(plant), dtype=np.int64)
        self.nh = len(self.slots)
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._spec = spec
        self._state0 = np.empty(mujoco.mj_stateSize(self.m, spec))
        self.loads = np.zeros(self.nc)       # the bench's external loads (none)

    # --- save and restore everything a step touches
    def save(self):
        mujoco.mj_getState(self.m, self.d, self._state0, self._spec)
        return self._state0.copy(), self.p.hs.copy()

    def restore(self, saved):
        state, hs = saved
        mujoco.mj_setState(self.m, self.d, state, self._spec)
        self.p.hs[:] = hs
        mujoco.mj_forward(self.m, self.d)

    def x(self) -> np.ndarray:
        return np.concatenate([np.zeros(self.nv), self.d.qvel.copy()])   # position as tangent

    def h(self) -> np.ndarray:
        return self.p.hs[:, self.slots].reshape(-1).copy()

    def set_x(self, qpos0, dx):
        qpos = qpos0.copy()
        mujoco.mj_integratePos(self.m, qpos, dx[:self.nv], 1.0)
        self.d.qpos[:] = qpos
        self.d.qvel[:] = dx[self.nv:]

    def set_h(self, h):
        self.p.hs[:, self.slots] = h.reshape(self.nc, self.nh)

    def hydraulics(self, qpos0, dx, h, u):
        """The hydraulics of one physics step (the closed loop's mj_step1, then the plant's
        compiled apply_forces): the new ODE states and the forces written to ctrl."""
        self.set_x(qpos0, dx)
        self.set_h(h)
        mujoco.mj_step1(self.m, self.d)
        self.p._apply(u, self.loads)
        return self.h(), self.d.ctrl.copy()

    def whole_step(self, qpos0, dx, h, u):
        """One physics step as the closed loop takes it, from (x, h) with commands u; returns
        (x', h'), x' with the position as a tangent from qpos0."""
        self.hydraulics(qpos0, dx, h, u)
        mujoco.mj_step2(self.m, self.d)
        dq = np.zeros(self.nv)
        mujoco.mj_differentiatePos(self.m, dq, 1.0, qpos0, self.d.qpos)
        return np.concatenate([dq, self.d.qvel]), self.h()

    def rods(self, qpos0, dx) -> np.ndarray:
        """Rod positions [m] at the mechanical state (as the controllers read them)."""
        self.set_x(qpos0, dx)
        mujoco.mj_fwdPosition(self.m, self.d)
        mujoco.mj_fwdVelocity(self.m, self.d)
        return np.array([self.p.position_m(c) for c in self.p.cylinders])


# ---------------------------------------------------------------- the equilibrium
def holding_equilibrium(plant, tol: float = 1e-10) -> np.ndarray:
    """Put ``plant`` (at rest at its pose) into the hydraulic equilibrium that holds it there
    and return the valve commands u0 [V] that keep it: per cylinder, its ODE states unchanged by
    a physics step and its rod force equal to what the pose needs at rest (the arm: MuJoCo's
    inverse dynamics; the bench: its external load, 0). Solved by Newton's method on the
    plant's own compiled hydraulics (the valve's null flow balances the piston leak)."""
    return _equilibrium(plant, None, tol)


def moving_equilibrium(plant, qvel: np.ndarray, qacc: np.ndarray,
                       u_guess_V: np.ndarray | None = None, tol: float = 1e-10) -> np.ndarray:
    """The frozen-time operating point of ``plant`` (an arm at its pose) moving with joint
    velocities ``qvel`` and accelerations ``qacc`` (the plan's): its hydraulic ODE states
    unchanged by a physics step (the valve's flow feeds the rods' motion and the leaks: the
    chambers' pressures momentarily steady, the lands at their actual pressure drops) and each
    rod force what MuJoCo's inverse dynamics needs for (qvel, qacc) plus the seals' sliding
    friction (the dry-friction constraint's level, against the motion). Returns the valve
    commands [V]; the plant is left in that state, moving at ``qvel``. ``u_guess_V``: the
    commands the solve starts from (e.g. the planned speed's feed-forward)."""
    return _equilibrium(plant, (np.asarray(qvel, float), np.asarray(qacc, float), u_guess_V),
                        tol)


#: the speed fractions the moving point's solve goes through; where those stall (the soft
#: plant at 2.5 s with 1000 kg: a step crosses the underlap's edge), the finer ones
MOVING_CONTINUATION = (0.25, 0.5, 0.75, 1.0)
MOVING_CONTINUATION_FINE = tuple(k / 20 for k in range(1, 21))


def _moving_forces(plant, qvel, qacc) -> np.ndarray:
    """Rod forces [N] for (qvel, qacc) at the plant's pose, the dry friction aside: MuJoCo's
    inverse dynamics with the friction-loss constraints off, solved on the two arm joints."""
    m, d = plant.m, plant.d
    floss = m.tendon_frictionloss.copy(), m.dof_frictionloss.copy()
    try:
        m.tendon_frictionloss[:] = 0.0
        m.dof_frictionloss[:] = 0.0
        d.qvel[:], d.qacc[:] = qvel, qacc
        mujoco.mj_inverse(m, d)
        tau = d.qfrc_inverse[:2].copy()
    finally:
        m.tendon_frictionloss[:], m.dof_frictionloss[:] = floss
    moment = plant.moment_arms()[:, :2]
    return np.linalg.solve(moment.T, tau)


def _equilibrium(plant, motion, tol: float) -> np.ndarray:
    """holding_equilibrium (``motion`` None) or moving_equilibrium (``motion``: qvel, qacc)."""
    from scipy.optimize import root
    parts = _StepParts(plant)
    d = plant.d
    d.qvel[:] = 0.0 if motion is None else motion[0]
    mujoco.mj_forward(plant.m, d)
    # the moving point is reached by continuation in the speed (a Newton step from rest does
    # not converge at the highest load): each fraction's solution starts the next
    fractions = (1.0,) if motion is None else MOVING_CONTINUATION
    forces = {}
    if motion is not None:
        for fr in sorted({*MOVING_CONTINUATION, *MOVING_CONTINUATION_FINE}):
            forces[fr] = _moving_forces(plant, fr * motion[0], fr * fr * motion[1])
        d.qvel[:] = motion[0]
        mujoco.mj_forward(plant.m, d)
        force = forces[1.0]
    elif hasattr(plant, "static_cylinder_forces"):
        force = np.asarray(plant.static_cylinder_forces(), dtype=float)
    else:
        force = np.array([plant.load_N[c] for c in plant.cylinders], dtype=float)
    saved = parts.save()
    qpos0 = d.qpos.copy()
    nc, nh = parts.nc, parts.nh
    h0 = parts.h()
    scale = np.concatenate([_slot_scales(plant.hp[c], plant.hs[c], slots_of(plant)) for c in range(nc)])
    u_scale = np.array([plant.hp[c, _hyd.H_IMAX] / plant.hp[c, _hyd.H_KA] for c in range(nc)])
    f_scale = np.array([max(abs(f), 1e3) for f in force])
    act = plant.act
    x_full = parts.x()                     # (0, qvel): at rest, or moving
    ten = getattr(plant, "_ten", None)
    rod_sign = (np.sign([plant.velocity_m_s(c) for c in plant.cylinders])
                if motion is not None else np.zeros(nc))
    stage = {"x": x_full, "force": force}

    def residual(z):
        h = h0 + z[:nc * nh] * scale
        u = z[nc * nh:] * u_scale
        h1, ctrl = parts.hydraulics(qpos0, stage["x"], h, u)
        need = stage["force"]
        if motion is not None and ten is not None:
            # sliding: the constraint's level (the step writes it from the new pressures)
            # against the motion, which the rod force overcomes
            need = need + plant.m.tendon_frictionloss[ten] * rod_sign
        return np.concatenate([(h1 - h) / scale * 1e3, (ctrl[act] - need) / f_scale])

    if plant.hp[0, _hyd.H_CB] != 0.0:
        # counterbalance valves: the held state is not unique (the chambers are shut in by
        # their poppets at whatever pressures hold the load, the lines vented): take the held
        # state as it is, valves centred, and check that a step leaves it there
        res = residual(np.zeros(nc * (nh + 1)))
        parts.restore(saved)
        if not np.all(np.abs(res) < 1e-3):
            raise RuntimeError(f"the counterbalance-held state is not at rest (residual "
                               f"{np.max(np.abs(res)):.2e})")
        return np.zeros(nc)
    nv = parts.nv

    def solve(fractions):
        z0 = np.zeros(nc * (nh + 1))
        if motion is not None and motion[2] is not None:
            # start from the caller's guess (the feed-forward command of the rods' speed):
            # Newton from the null command stalls at the underlap's edge (the flow gain halves)
            z0[nc * nh:] = fractions[0] * np.asarray(motion[2], float) / u_scale
        for fr in fractions:
            stage["x"] = np.concatenate([x_full[:nv], fr * x_full[nv:]])
            stage["force"] = forces.get(fr, force)
            sol = root(residual, z0, method="hybr", tol=tol)
            parts.restore(saved)
            z0 = sol.x
        res = residual(sol.x)
        parts.restore(saved)
        return sol, res

    sol, res = solve(fractions)
    if motion is not None and not np.all(np.abs(res) < 1e-6):
        sol, res = solve(MOVING_CONTINUATION_FINE)
    if not np.all(np.abs(res) < 1e-6):
        raise RuntimeError(f"no {'holding' if motion is None else 'moving'} equilibrium found "
                           "at this pose (residual "
                           f"{np.max(np.abs(res)):.2e}): {sol.message}")
    parts.set_h(h0 + sol.x[:nc * nh] * scale)
    u0 = sol.x[nc * nh:] * u_scale
    mujoco.mj_forward(plant.m, d)
    return u0
