"""Off-screen rendering of the arm and the arc demo videos (MUJOCO_GL=egl, set at package import).

Frames are sampled at the video rate from simulation time (not one per physics step). Each
frame shows the arm from the side camera, the cylinders' barrels and rods (posed from the pins),
the planned clamp-head arc (green) and the actual clamp-head trace (red), and an overlay with
time, controller, load, and each cylinder's reference, position and error in mm. ``--compare``
tiles the four controllers in a 2 x 2 grid, run in lockstep on the same arc and load.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from rnmujoco.errors import UserError
from rnmujoco.physics.model import CYLINDERS, pose_cylinders

__all__ = ["ArmView", "DemoResult", "run_demo", "check_video_size"]

PLAN_RGBA = np.array([0.1, 0.85, 0.2, 0.9], dtype=np.float32)
TRACE_RGBA = np.array([0.95, 0.1, 0.1, 1.0], dtype=np.float32)


_FFMPEG_SHIM = """#!{python}
# rnmujoco's ffmpeg for mediapy: mediapy 1.2 passes -vsync, which ffmpeg 7 and later (the one
# imageio-ffmpeg ships) removed; translate it to -fps_mode and run the real ffmpeg.
import os, sys
real = {real!r}
args, i = [], 1
while i < len(sys.argv):
    if sys.argv[i] == "-vsync" and i + 1 < len(sys.argv):
        mode = {{"0": "passthrough", "1": "cfr", "2": "vfr"}}.get(sys.argv[i + 1], sys.argv[i + 1])
        args += ["-fps_mode", mode]
        i += 2
    else:
        args.append(sys.argv[i])
        i += 1
os.execv(real, [real] + args)
"""


def setup_mediapy() -> str:
    """Point mediapy at imageio-ffmpeg's binary through a small shim that translates the
    ``-vsync`` option mediapy 1.2 passes (removed in ffmpeg 7) into ``-fps_mode``, so that
    ``mediapy.write_video`` and ``mediapy.read_video`` both work. Returns the shim's path."""
    import hashlib
    import sys
    import tempfile

    import imageio_ffmpeg
    import mediapy
    real = imageio_ffmpeg.get_ffmpeg_exe()
    text = _FFMPEG_SHIM.format(python=sys.executable, real=real)
    tag = hashlib.sha256(text.encode()).hexdigest()[:12]
    shim = Path(tempfile.gettempdir()) / f"rnmujoco-ffmpeg-{os.getuid()}-{tag}"
    if not shim.exists():
        tmp = shim.with_name(f"{shim.name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.chmod(0o755)
        os.replace(tmp, shim)
    mediapy.set_ffmpeg(str(shim))
    return str(shim)


def read_video(path: str | Path) -> np.ndarray:
    """The frames of a video (e.g. the demo's MP4) as an array (frames, height, width, 3),
    through mediapy with :func:`setup_mediapy`."""
    import mediapy
    setup_mediapy()
    return np.asarray(mediapy.read_video(str(path)))


def check_video_size(m: mujoco.MjModel, width: int, height: int, grid: bool) -> None:
    """The panel must fit MuJoCo's off-screen buffer; H.264 (yuv420p) needs even sizes."""
    ow, oh = m.vis.global_.offwidth, m.vis.global_.offheight
    pw, ph = (width // 2, height // 2) if grid else (width, height)
    if width < 16 or height < 16:
        raise UserError(f"video size {width}x{height} is too small; allowed: at least 16x16")
    if width % 2 or height % 2 or (grid and (pw % 2 or ph % 2)):
        raise UserError(f"video size {width}x{height} is not allowed; allowed: even width and "
                        f"height{' (divisible by 4 for --compare)' if grid else ''}")
    if pw > ow or ph > oh:
        raise UserError(f"video {'panel ' if grid else ''}size {pw}x{ph} exceeds the model's "
                        f"off-screen buffer {ow}x{oh}; allowed: up to {ow}x{oh}"
                        f"{' per panel' if grid else ''}")


TRACE_SPACING_M = 0.01


class ArmView:
    """Renders one arm simulation with the planned arc and the clamp-head trace."""

    def __init__(self, m: mujoco.MjModel, width: int, height: int, plan_xy: np.ndarray,
                 max_trace: int = 4000):
        self.m = m
        self.renderer = mujoco.Renderer(m, height=height, width=width,
                                        max_geom=m.ngeom + 200 + len(plan_xy) + max_trace)
        self.cam = m.camera("side").id
        self.plan = [np.array([x, 0.0, y]) for x, y in plan_xy]
        self.trace: list[np.ndarray] = []
        self.width, self.height = width, height

    def _connector(self, scene, a, b, rgba, width_px):
        """A line segment a-b, ``width_px`` pixels wide: a line geom costs almost nothing to
        draw, where a capsule per segment (hundreds by the end of the arc) tripled the frame
        time of the software renderer."""
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), rgba)
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width_px, a, b)
        scene.ngeom += 1

    def frame(self, d: mujoco.MjData) -> np.ndarray:
        m = self.m
        mujoco.mj_kinematics(m, d)
        pose_cylinders(m, d)
        mujoco.mj_kinematics(m, d)  # mocap bodies take their new pose in the kinematics pass
        head = d.site("O1").xpos.copy()
        # a trace point per 10 mm of clamp-head travel (6 px in the default view), not per
        # frame: the line count, and with it the software renderer's time, stays small
        if not self.trace or np.linalg.norm(head - self.trace[-1]) >= TRACE_SPACING_M:
            self.trace.append(head)
        self.renderer.update_scene(d, camera=self.cam)
        scene = self.renderer.scene
        for a, b in zip(self.plan[:-1], self.plan[1:]):
            self._connector(scene, a, b, PLAN_RGBA, 3.0)
        for a, b in zip(self.trace[:-1], self.trace[1:]):
            self._connector(scene, a - [0, 0.02, 0], b - [0, 0.02, 0], TRACE_RGBA, 4.0)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


def _font(size: int):
    from PIL import ImageFont
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def overlay(img: np.ndarray, lines: list[str]) -> np.ndarray:
    """Text box in the top-left corner of a frame (PIL)."""
    from PIL import Image, ImageDraw
    h = img.shape[0]
    size = max(8, h // 34)
    pil = Image.fromarray(img)
    draw = ImageDraw.Draw(pil, "RGBA")
    font = _font(size)
    pad = max(2, size // 3)
    widths = [draw.textlength(s, font=font) for s in lines]
    box_w = int(max(widths) + 2 * pad)
    box_h = int(len(lines) * (size + pad) + pad)
    draw.rectangle([0, 0, box_w, box_h], fill=(0, 0, 0, 150))
    for i, s in enumerate(lines):
        draw.text((pad, pad + i * (size + pad)), s, fill=(255, 255, 255, 255), font=font)
    return np.asarray(pil)


@dataclass
class DemoResult:
    path: Path
    still: Path
    frames: int
    duration_s: float
    size_bytes: int
    wall_s: float
    errors_mm: dict[str, dict[str, float]]   # controller -> {"AC rms": .., "AC max": .., ...}
    diverged: dict[str, str]


def _lines(ctrl: str, load_kg: float, t: float, loop) -> list[str]:
    k = max(0, loop.k - 1)
    out = [f"t = {t:5.2f} s   {ctrl}   load {load_kg:.0f} kg"]
    for c in CYLINDERS:
        d = loop.data[c]
        r, y = d["ref_m"][k] * 1e3, d["pos_m"][k] * 1e3
        out.append(f"{c}: ref {r:6.1f}  pos {y:6.1f}  err {r - y:+6.2f} mm")
    return out


def run_demo(params, controllers: list, load_kg: float, out: Path, width: int, height: int,
             fps: float, duration_s: float | None = None, progress=None) -> DemoResult:
    """Simulate the round-trip arc with each controller (1 to 4: built-in names, plug-in specs
    or objects) and write one MP4 (a 2 x 2 grid for several) plus a PNG still beside it."""
    import mediapy

    from rnmujoco.control.controllers.plugins import resolve_controller
    from rnmujoco.outputs import atomic_path
    from rnmujoco.physics.model import ARM_XML, _compiled
    from rnmujoco.simulation.runner import make_loop
    from rnmujoco.simulation.scenarios import check_arm_load, make_scenario
    if not 1 <= len(controllers) <= 4:
        from rnmujoco.errors import UserError
        raise UserError(f"{len(controllers)} controllers given to the demo; allowed: 1 to 4 "
                        "(a 2 x 2 grid)")
    choices = [resolve_controller(c) for c in controllers]
    controllers = [c.label for c in choices]
    grid = len(controllers) > 1
    check_video_size(_compiled(str(ARM_XML)), width, height, grid)  # before any work
    scenario = make_scenario("arc", None, params.simulation.control_period_s, 0, load_kg)
    check_arm_load(params, load_kg)
    loops = [make_loop(scenario, c, params) for c in choices]
    pw, ph = (width // 2, height // 2) if grid else (width, height)
    plan_xy = np.column_stack(scenario.plan.head_xy(np.linspace(0, scenario.plan.duration_s, 80)))
    views = [ArmView(lp.plant.m, pw, ph, plan_xy) for lp in loops]
    end = scenario.duration_s if duration_s is None else min(duration_s, scenario.duration_s)
    n_frames = int(math.floor(end * fps + 1e-9)) + 1
    still_at = min(n_frames - 1, int(round(min(end, scenario.plan.duration_s) * fps)))
    still = None
    diverged: dict[str, str] = {}
    setup_mediapy()
    t0 = time.perf_counter()
    from rnmujoco.errors import DivergenceError
    with atomic_path(out) as tmp:
        with mediapy.VideoWriter(tmp, shape=(height, width), fps=fps, codec="h264") as writer:
            for f in range(n_frames):
                t_frame = f / fps
                panels = []
                for ctrl, lp, view in zip(controllers, loops, views):
                    while not lp.done and lp.k * lp.tc <= t_frame + 1e-9 and ctrl not in diverged:
                        try:
                            lp.step()
                        except DivergenceError as exc:
                            diverged[ctrl] = str(exc)
                    img = view.frame(lp.plant.d)
                    lines = _lines(ctrl, load_kg, min(t_frame, lp.k * lp.tc), lp)
                    if ctrl in diverged:
                        lines.append("DIVERGED: " + diverged[ctrl][:60])
                    panels.append(overlay(img, lines))
                if grid:       # 2 x 2, empty tiles black
                    tiles = panels + [np.zeros_like(panels[0])] * (4 - len(panels))
                    top = np.concatenate(tiles[:2], axis=1)
                    bottom = np.concatenate(tiles[2:4], axis=1)
                    frame = np.concatenate([top, bottom], axis=0)
                else:
                    frame = panels[0]
                writer.add_image(frame)
                if f == still_at:
                    still = frame.copy()
                if progress:
                    progress(f + 1, n_frames)
    for v in views:
        v.close()
    still_path = out.with_suffix(".png")
    with atomic_path(still_path) as tmp:
        mediapy.write_image(tmp, still)
    errors = {}
    for ctrl, lp in zip(controllers, loops):
        rec = lp.recording()
        e = {}
        for c in CYLINDERS:
            err = (rec.data[c]["ref_m"] - rec.data[c]["pos_m"]) * 1e3
            e[f"{c} rms"] = float(np.sqrt(np.nanmean(err ** 2)))
            e[f"{c} max"] = float(np.nanmax(np.abs(err)))
        errors[ctrl] = e
    return DemoResult(out, still_path, n_frames, (n_frames - 1) / fps if n_frames > 1 else 0.0,
                      out.stat().st_size, time.perf_counter() - t0, errors, diverged)
