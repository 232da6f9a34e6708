"""The MuJoCo models: loading, named accessors, the arm's geometry as read from the MJCF.

``models/roughneck.xml`` is the one record of the arm's geometry. :class:`ArmGeometry` is built
from the compiled model's site positions (pins O3, A, C, O2, D, E, O1) and tendon ranges (strokes),
so kinematics and MuJoCo cannot disagree.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from rnmujoco.errors import ParameterError

__all__ = [
    "MODELS_DIR", "ARM_XML", "BENCH_XML", "CYLINDERS", "ArmGeometry", "arm_geometry",
    "load_arm", "load_bench", "set_clamp_head_load", "pose_cylinders", "Polar",
]

CYLINDERS = ("AC", "DE")


def _models_dir() -> Path:
    env = os.environ.get("RNMUJOCO_MODELS")
    if env:
        return Path(env)
    # package data (so an installed wheel finds the arm); the repository's models/ links here
    return Path(str(resources.files("rnmujoco") / "physics" / "models"))


MODELS_DIR = _models_dir()
ARM_XML = MODELS_DIR / "roughneck.xml"
BENCH_XML = MODELS_DIR / "cylinder_bench.xml"


@dataclass(frozen=True)
class Polar:
    """A point in a body frame of the x-z plane: distance r [m] and angle phi [rad] from +x."""

    r: float
    phi: float

    @classmethod
    def of(cls, xz: np.ndarray) -> "Polar":
        return cls(float(math.hypot(xz[0], xz[1])), float(math.atan2(xz[1], xz[0])))


@dataclass(frozen=True)
class ArmGeometry:
    """Planar geometry of the arm in the x-z plane, origin O3 (metres, radians).

    big_arm_m = |O3O2|, small_arm_m = |O2O1|. ``A`` is in the base frame about O3; ``C`` in the
    big-arm frame about O3; ``D`` in the big-arm frame about O2; ``E`` in the small-arm frame about
    O2. Cylinder lengths are pin-to-pin; ``*_min_m`` is fully retracted, ``*_stroke_m`` the stroke.
    """

    big_arm_m: float
    small_arm_m: float
    A: Polar
    C: Polar
    D: Polar
    E: Polar
    ac_min_m: float
    ac_stroke_m: float
    de_min_m: float
    de_stroke_m: float

    def stroke_m(self, cylinder: str) -> float:
        return self.ac_stroke_m if cylinder == "AC" else self.de_stroke_m

    def min_length_m(self, cylinder: str) -> float:
        return self.ac_min_m if cylinder == "AC" else self.de_min_m


def _xz(v: np.ndarray) -> np.ndarray:
    return np.array([v[0], v[2]], dtype=float)


def arm_geometry_from_model(m: mujoco.MjModel) -> ArmGeometry:
    """Read the geometry from a compiled arm model (site positions are in their body frames)."""
    site = lambda n: _xz(m.site_pos[m.site(n).id])  # noqa: E731
    big_pos = m.body_pos[m.body("big_arm").id]
    small_pos = m.body_pos[m.body("small_arm").id]
    if np.any(np.abs(big_pos) > 1e-12):
        raise ValueError("roughneck.xml: big_arm must be placed at O3 (the base origin)")
    o2 = site("O2")
    if np.any(np.abs(_xz(small_pos) - o2) > 1e-12):
        raise ValueError("roughneck.xml: small_arm must be placed at site O2")
    if np.any(np.abs(site("O3")) > 1e-12) or abs(o2[1]) > 1e-12 or abs(site("O1")[1]) > 1e-12:
        raise ValueError("roughneck.xml: O3 must be the base origin, O2 and O1 on the arms' x axes")
    ac = m.tendon_range[m.tendon("AC").id]
    de = m.tendon_range[m.tendon("DE").id]
    return ArmGeometry(
        big_arm_m=float(o2[0]), small_arm_m=float(site("O1")[0]),
        A=Polar.of(site("A")), C=Polar.of(site("C")),
        D=Polar.of(site("D") - o2), E=Polar.of(site("E")),
        ac_min_m=float(ac[0]), ac_stroke_m=float(ac[1] - ac[0]),
        de_min_m=float(de[0]), de_stroke_m=float(de[1] - de[0]),
    )


@lru_cache(maxsize=4)
def _compiled(path: str) -> mujoco.MjModel:
    """The pristine compiled model of an MJCF file (never modified: callers copy it)."""
    return mujoco.MjModel.from_xml_path(path)


def arm_geometry(path: str | Path = ARM_XML) -> ArmGeometry:
    """The arm geometry of ``roughneck.xml`` (compiled once, cached)."""
    return arm_geometry_from_model(_compiled(str(path)))


def load_arm(timestep_s: float, clamp_head_load_kg: float,
             path: str | Path = ARM_XML) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A fresh arm model and data at the ``home`` keyframe with the given load at J (a copy of
    the model compiled once per process: compiling costs 20 ms, copying 3 ms)."""
    m = copy.copy(_compiled(str(path)))
    m.opt.timestep = timestep_s
    d = mujoco.MjData(m)
    set_clamp_head_load(m, d, clamp_head_load_kg)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    return m, d


def set_clamp_head_load(m: mujoco.MjModel, d: mujoco.MjData, load_kg: float) -> None:
    """Put ``load_kg`` at the clamp head's centre of gravity J (a point mass at the body's CoM,
    so the inertia about J is unchanged), then recompute the model's derived constants."""
    if not math.isfinite(load_kg) or load_kg < 0:
        raise ParameterError(f"clamp-head load = {load_kg!r} kg is not allowed; allowed: "
                             "a finite mass >= 0 kg")
    head = m.body("clamp_head").id
    # The structure's mass comes from the pristine compiled XML, so repeated calls don't add up.
    m.body_mass[head] = clamp_head_structure_kg() + load_kg
    mujoco.mj_setConst(m, d)


def clamp_head_structure_kg(path: str | Path = ARM_XML) -> float:
    """Mass of the clamp head itself (without the load), as written in the MJCF."""
    m = _compiled(str(path))
    return float(m.body_mass[m.body("clamp_head").id])


def load_bench(cylinder: str, timestep_s: float, mass_kg: float, damping_N_s_m: float,
               path: str | Path = BENCH_XML) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The single-cylinder bench with the stroke of ``cylinder`` ("AC" or "DE") from the arm."""
    if cylinder not in CYLINDERS:
        raise ParameterError(f"cylinder = {cylinder!r} is not known; allowed: AC, DE")
    geo = arm_geometry()
    m = copy.copy(_compiled(str(path)))
    m.opt.timestep = timestep_s
    j = m.joint("rod").id
    m.jnt_range[j] = (0.0, geo.stroke_m(cylinder))
    m.body_mass[m.body("piston").id] = mass_kg
    m.dof_damping[m.jnt_dofadr[j]] = damping_N_s_m
    d = mujoco.MjData(m)
    mujoco.mj_setConst(m, d)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    return m, d


def _quat_z_to(direction: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) rotating +z onto ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    v = direction / np.linalg.norm(direction)
    c = float(np.dot(z, v))
    axis = np.cross(z, v)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.array([1.0, 0, 0, 0]) if c > 0 else np.array([0.0, 1, 0, 0])
    angle = math.atan2(s, c)
    axis /= s
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def pose_cylinders(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """Place the visual barrel at the cylinder's base pin and the rod at its rod-end pin, both
    aligned with the pin-to-pin line (call after mj_forward / mj_kinematics)."""
    for name, base, rod_end in (("AC", "A", "C"), ("DE", "D", "E")):
        pa = d.site(base).xpos
        pc = d.site(rod_end).xpos
        axis = pc - pa
        barrel = m.body_mocapid[m.body(f"{name}_barrel").id]
        rod = m.body_mocapid[m.body(f"{name}_rod").id]
        d.mocap_pos[barrel] = pa
        d.mocap_quat[barrel] = _quat_z_to(axis)
        d.mocap_pos[rod] = pc
        d.mocap_quat[rod] = _quat_z_to(-axis)
