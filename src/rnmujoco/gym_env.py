"""``rnmujoco/RoughneckArc-v0``: the arm on the round-trip arc as a Gymnasium environment.

    import gymnasium as gym, rnmujoco          # importing rnmujoco registers the id
    env = gym.make("rnmujoco/RoughneckArc-v0", load_kg=800, frame_skip=10)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

The plant is the package's (MuJoCo arm, both cylinders' hydraulic pressure model, the seals'
friction, the defaults' oil); the policy replaces the controllers. One control tick is 1 ms, as
for the built-in controllers; ``frame_skip`` ticks per ``step`` hold the action (zero-order
hold), and every tick runs the same compiled physics as ``rnmujoco compare``.

- Action: the two valve commands [V], (u_AC, u_DE) in [-333.3, 333.3] (the command that
  saturates the solenoid current, current_limit / Ka).
- Observation (float64, SI): index 0-1 the references r_AC, r_DE [m]; 2-3 the rod positions
  y_AC, y_DE [m] (as the transducer gives them: ``[sensing]``); 4-5 the rod velocities [m/s];
  6-7 the reference velocities [m/s]; 8-11 the chamber pressures P1_AC, P2_AC, P1_DE, P2_DE [Pa].
  Rod positions are 0 at full retraction. They are the state at the start of the next tick,
  before its command: what a controller reads.
- Reward: -(|r_AC - y_AC| + |r_DE - y_DE|) in mm, summed over the step's ticks (the true
  positions).
- An episode is the 20 s round-trip arc (20,001 ticks): ``terminated`` at its end, or early
  if the plant leaves its physical range (``info["error"]`` says where); never ``truncated``.
- Options of ``make`` or ``reset(options=...)``: ``load_kg`` (clamp-head load, default the
  parameters' 500 kg), ``temperature_c`` (oil), ``case`` ("arc" or "arc-random-load", whose
  clamp-head force history comes from the reset's seed), ``params`` (a Params or TOML path).
- ``render_mode="rgb_array"``: frames of the demo's renderer (arm, planned arc, trace).
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np

from rnmujoco.errors import DivergenceError, UserError
from rnmujoco.experiments.cases import case_scenarios
from rnmujoco.params import Params, load_params
from rnmujoco.physics.oil import at_temperature
from rnmujoco.simulation.runner import make_loop

__all__ = ["RoughneckArcEnv", "ENV_ID", "register"]

ENV_ID = "rnmujoco/RoughneckArc-v0"
CASES = ("arc", "arc-random-load")


class _Held:
    """The policy's command for one cylinder, held over the step's ticks (the loop calls it
    through the plug-in protocol)."""

    name = "policy"

    def __init__(self):
        self.u = 0.0

    def reset(self, measured_m):
        pass

    def __call__(self, reference_m, measured_m, dt_s):
        return self.u


class RoughneckArcEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, load_kg: float | None = None, temperature_c: float | None = None,
                 case: str = "arc", frame_skip: int = 1, render_mode: str | None = None,
                 params: Params | str | None = None, width: int = 640, height: int = 360):
        if render_mode not in (None, "rgb_array"):
            raise UserError(f"render_mode {render_mode!r} is not allowed; allowed: None, "
                            "'rgb_array'")
        if isinstance(frame_skip, bool) or not isinstance(frame_skip, int) or frame_skip < 1:
            raise UserError(f"frame_skip {frame_skip!r} is not allowed; allowed: an integer "
                            ">= 1 (control ticks per step)")
        self.render_mode = render_mode
        self.frame_skip = frame_skip
        self.width, self.height = width, height
        self._options = {"load_kg": load_kg, "temperature_c": temperature_c, "case": case,
                         "params": params}
        self._check(self._options)
        base = self._params(params)
        u_max = base.hydraulics.current_limit_mA / base.hydraulics.amplifier_gain_mA_V
        self.action_space = gym.spaces.Box(-u_max, u_max, (2,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (12,), dtype=np.float64)
        self._loop = None
        self._view = None

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _params(params) -> Params:
        if params is None:
            return load_params()
        if isinstance(params, Params):
            return params
        return load_params(params)

    @staticmethod
    def _check(o: dict) -> None:
        if o["case"] not in CASES:
            raise UserError(f"case {o['case']!r} is not allowed; allowed: {', '.join(CASES)}")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        opts = dict(self._options)
        for key, value in (options or {}).items():
            if key not in opts:
                raise UserError(f"reset option {key!r} is not allowed; allowed: "
                                f"{', '.join(opts)}")
            opts[key] = value
        self._check(opts)
        params = self._params(opts["params"])
        if opts["temperature_c"] is not None:
            params = at_temperature(params, opts["temperature_c"])
        run_seed = 0 if seed is None else int(seed)
        scenario = case_scenarios(opts["case"], params, run_seed, opts["load_kg"])["arm"]
        self._held = {"AC": _Held(), "DE": _Held()}
        held = self._held
        self._loop = make_loop(scenario, lambda cyl, p: held[cyl], params, record_terms=False)
        self._scenario = scenario
        self._error = None
        if self._view is not None:
            self._view.close()
            self._view = None
        return self._observation(), self._info()

    # ------------------------------------------------------------------ stepping
    def step(self, action):
        if self._loop is None:
            raise UserError("step() before reset(); allowed: call reset() first")
        if self._loop.done or self._error is not None:
            raise UserError("step() after the episode ended; allowed: call reset() first")
        a = np.asarray(action, dtype=float).reshape(2)
        if not np.all(np.isfinite(a)):
            raise UserError(f"action {action!r} is not allowed; allowed: two finite valve "
                            "commands in volts")
        lo, hi = float(self.action_space.low[0]), float(self.action_space.high[0])
        self._held["AC"].u, self._held["DE"].u = (min(max(float(v), lo), hi) for v in a)
        k0 = self._loop.k
        try:
            self._loop.advance(self.frame_skip)
        except DivergenceError as exc:
            self._error = str(exc)
        k1 = self._loop.k
        rec = self._loop.rec
        e = np.abs(rec[k0:k1, :, 0] - rec[k0:k1, :, 1])      # |ref - pos| per tick, cylinder
        reward = -float(np.nansum(e)) * 1e3
        terminated = bool(self._loop.done or self._error is not None)
        return self._observation(), reward, terminated, False, self._info()

    def _observation(self) -> np.ndarray:
        lp = self._loop
        p, d = lp.plant, lp.plant.d
        k = min(lp.k, lp.n - 1)
        mujoco.mj_step1(p.m, d)          # positions and velocities of the coming tick
        obs = np.empty(12)
        for i, c in enumerate(lp.cyls):
            obs[i] = lp.ref[k, i]
            obs[2 + i] = float(p.pos_src[p.pidx[i]] - p.poff[i])
            obs[4 + i] = float(p.vel_src[p.pidx[i]])
            obs[6 + i] = lp.ref_vel[k, i]
            obs[8 + 2 * i] = p.hydraulics[c].p1_Pa
            obs[9 + 2 * i] = p.hydraulics[c].p2_Pa
        return obs

    def _info(self) -> dict:
        lp = self._loop
        return {"t_s": lp.k * lp.tc, "tick": lp.k, "load_kg": self._scenario.load_kg,
                "error": self._error}

    # ------------------------------------------------------------------ the rest
    def recording(self):
        """The episode so far, as ``rnmujoco.simulation.loop.Recording`` (for the metrics)."""
        rec = self._loop.recording()
        rec.info.update(case=self._scenario.name, controller="policy",
                        seed=self._scenario.seed, load_kg=self._scenario.load_kg)
        return rec

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from rnmujoco.render import ArmView
        if self._view is None:
            sc = self._scenario
            plan_xy = np.column_stack(sc.plan.head_xy(np.linspace(0, sc.plan.duration_s, 80)))
            self._view = ArmView(self._loop.plant.m, self.width, self.height, plan_xy)
        return self._view.frame(self._loop.plant.d)

    def close(self):
        if self._view is not None:
            self._view.close()
            self._view = None


def register() -> None:
    """Register ``rnmujoco/RoughneckArc-v0`` with Gymnasium (once; importing rnmujoco does it)."""
    from gymnasium.envs.registration import register as gym_register
    from gymnasium.envs.registration import registry
    if ENV_ID not in registry:
        gym_register(id=ENV_ID, entry_point="rnmujoco.gym_env:RoughneckArcEnv",
                     max_episode_steps=None)

