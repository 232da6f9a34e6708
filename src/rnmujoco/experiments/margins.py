"""``rnmujoco margins``: every controller's loop margins per cylinder, pose and load, measured
in closed loop (:mod:`rnmujoco.analysis.loop_response`), written as one folder.

Writes ``margins.csv`` and ``margins.json`` (one record per controller, cylinder, pose and load:
:data:`MARGIN_COLUMNS`), ``bode-<controller>.png`` and ``nyquist-<controller>.png``,
``report.md`` (the margins section) and ``manifest.json``; the folder is swapped in whole when
complete (:func:`rnmujoco.outputs.staged_output_dir`). With ``moving``: also ``moving.csv``
(:data:`MOVING_COLUMNS`), the linear model's margins at each pose and load held and frozen in
time while the rods move at the plan's speed (:func:`moving_records`), and its report section.
"""

from __future__ import annotations

import math
from pathlib import Path

from rnmujoco.analysis.linearize import arc_pose_s, pose_label
from rnmujoco.analysis.loop_response import DEFAULT_RMS_V, measure_loop
from rnmujoco.analysis.margin_report import margins_section
from rnmujoco.control.controllers.plugins import resolve_controller
from rnmujoco.errors import DivergenceError, UserError
from rnmujoco.outputs import file_label, write_csv, write_json, write_manifest, write_text
from rnmujoco.params import Params

__all__ = ["MARGIN_COLUMNS", "MOVING_COLUMNS", "MOVING_POSES", "parse_poses", "parse_loads",
           "plant_label", "margin_records", "moving_records", "run_margins", "QUICK"]

#: the columns of moving.csv: per controller, cylinder, pose and load, the linear loops held
#: and moving (Ms and where it peaks, the closed loop's first-mode damping and frequency, stable
#: or not), and the loop identified in simulation while moving
#: (:mod:`rnmujoco.analysis.moving_response`): its Ms over the window's lines, the linear
#: model's over the same lines, where it peaks, the distortion and status, the lightly damped
#: modes whose lines were left quiet
MOVING_COLUMNS = ("controller", "cylinder", "pose", "load_kg", "rod_velocity_mm_s",
                  "ms_hold", "ms_moving", "zeta_first_hold", "zeta_first_moving",
                  "omega_first_hold_rad_s", "omega_first_moving_rad_s", "stable_hold",
                  "stable_moving", "ms_hz_hold", "ms_hz_moving", "ms_moving_identified", "ms_moving_linear_on_lines",
                  "ms_hz_moving_identified", "distortion_moving", "status_moving",
                  "guarded_modes_hz")
#: the poses --moving takes by default: a quarter and half way out, half way back (s on the
#: arc; at the start and the target the plan is at rest)
MOVING_POSES = "2.5,5,15"

#: the columns of margins.csv (and the keys of each margins.json record), units in the names
MARGIN_COLUMNS = ("controller", "cylinder", "pose", "load_kg", "plant", "status", "method",
                  "gm_db", "pm_deg", "crossover_hz", "ms", "phase_crossover_hz", "ms_hz",
                  "gm_low_db", "oscillation_hz", "oscillation_mm", "distortion",
                  "dry_friction")

#: a cheaper identification (compare's report): the same lines, one period instead of two
#: (40 s simulated instead of 70); a loop that oscillates by itself is reported so, without
#: the broken-loop measurement (its report row has no margins either way)
QUICK = {"periods": 1, "broken_if_oscillating": False}


def parse_poses(text: str) -> list:
    """``--poses``: a comma list of start, middle, target or times on the arc in s."""
    out = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        try:
            value = part if part in ("start", "middle", "target") else float(part)
        except ValueError:
            raise UserError(f"pose {part!r} is not allowed; allowed: start, middle, target or "
                            "a time on the arc in s") from None
        arc_pose_s(value)                                  # checks the range
        out.append(value)
    if not out:
        raise UserError("no poses given; allowed: start, middle, target or times on the arc")
    if len({pose_label(p) for p in out}) != len(out):
        raise UserError(f"poses {text!r} repeat a pose; allowed: each once")
    return out


def parse_loads(text: str) -> list[float]:
    """``--load-kg``: a comma list of clamp-head loads in kg (>= 0)."""
    out = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        try:
            v = float(part)
        except ValueError:
            raise UserError(f"load {part!r} kg is not a number") from None
        if not math.isfinite(v) or v < 0:
            raise UserError(f"load {part!r} kg is not allowed; allowed: a finite mass >= 0 kg")
        out.append(v)
    if not out:
        raise UserError("no loads given; allowed: a comma list of kg, e.g. 0,500,1000")
    if len(set(out)) != len(out):
        raise UserError(f"loads {text!r} repeat a value; allowed: each once")
    return out


def plant_label(params: Params) -> str:
    """What the ``plant`` column says: "nominal" for the package defaults, else the
    parameters file."""
    return "nominal" if params.source is None else str(params.source)


def _finite(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _record(r, controller: str, pose, load_kg: float, plant: str) -> dict:
    m = r.margins
    return {
        "controller": controller, "cylinder": r.cylinder, "pose": pose_label(pose),
        "load_kg": float(load_kg), "plant": plant, "status": r.status,
        "method": r.info.get("method"), "gm_db": _finite(m.gm_db), "pm_deg": _finite(m.pm_deg),
        "crossover_hz": _finite(m.crossover_hz), "ms": _finite(m.ms),
        "phase_crossover_hz": _finite(m.phase_crossover_hz), "ms_hz": _finite(m.ms_hz),
        "gm_low_db": _finite(m.gm_low_db), "oscillation_hz": _finite(r.info.get("oscillation_hz")),
        "oscillation_mm": _finite(r.info.get("oscillation_mm")),
        "distortion": _finite(r.distortion), "dry_friction": bool(r.info.get("dry_friction")),
    }


def _diverged_record(controller, cylinder, pose, load_kg, plant, dry) -> dict:
    rec = {k: None for k in MARGIN_COLUMNS}
    rec.update(controller=controller, cylinder=cylinder, pose=pose_label(pose),
               load_kg=float(load_kg), plant=plant, status="diverged", dry_friction=dry)
    return rec


def margin_records(params: Params, controllers, poses, loads, seed: int = 0,
                   rms_V: float = DEFAULT_RMS_V, dry_friction: bool = False, progress=None,
                   **identification) -> tuple[list[dict], dict]:
    """Measure every (controller, pose, load): the margin records and the loop responses
    ({controller label: {cylinder: [LoopResponse, ...]}}) for the plots. A run that diverges
    gives "diverged" records (its message in ``progress``'s log)."""
    from rnmujoco.physics.model import CYLINDERS
    from rnmujoco.simulation.scenarios import check_arm_load
    for kg in loads:
        check_arm_load(params, kg)
    plant = plant_label(params)
    records, responses = [], {}
    for choice in (resolve_controller(c) for c in controllers):
        per_cyl = responses.setdefault(choice.label, {c: [] for c in CYLINDERS})
        for pose in poses:
            for kg in loads:
                try:
                    out = measure_loop(choice, pose, kg, params, seed=seed, rms_V=rms_V,
                                       dry_friction=dry_friction, **identification)
                except DivergenceError as exc:
                    records += [_diverged_record(choice.label, c, pose, kg, plant, dry_friction)
                                for c in CYLINDERS]
                    if progress:
                        progress(f"{choice.label} {pose_label(pose)} {kg:g} kg: diverged: {exc}")
                    continue
                for c in CYLINDERS:
                    records.append(_record(out[c], choice.label, pose, kg, plant))
                    per_cyl[c].append(out[c])
                if progress:
                    progress(f"{choice.label} {pose_label(pose)} {kg:g} kg")
    return records, responses


def moving_records(params: Params, controllers, poses, loads, seed: int = 0,
                   rms_V: float = DEFAULT_RMS_V, progress=None) -> list[dict]:
    """The linear loops (:func:`rnmujoco.analysis.linear_loops.analyse`, dry friction off when
    held) at each pose and load, held and frozen in time while the rods move at the plan's
    speed there (the lands at their actual pressure drops; the seals sliding: the dry
    friction a constant force against the motion, its Stribeck fall-off and the viscous part as
    slopes): one record per controller, cylinder, pose and load (:data:`MOVING_COLUMNS`);
    beside them the loops identified in simulation while moving
    (:func:`rnmujoco.analysis.moving_response.measure_moving_loop`, multisine ``seed`` and
    ``rms_V``; a run that diverges leaves those columns empty, its status "diverged")."""
    import numpy as np

    from rnmujoco.analysis.linear_loops import analyse
    from rnmujoco.analysis.moving_response import (
        linear_on_lines,
        measure_moving_loop,
        ms_on_lines,
        window_fits,
    )
    from rnmujoco.control.trajectory import plan_arc
    plan = plan_arc(round_trip=True)
    held = [(p, float(kg)) for p in poses for kg in loads]
    moving = [(p, float(kg), "moving") for p in poses for kg in loads]
    out = []
    for choice in (resolve_controller(c) for c in controllers):
        a_hold = analyse(choice.spec or choice.label, params, "arm", held)
        a_move = analyse(choice.spec or choice.label, params, "arm", moving, keep_response=True)
        for (pose, kg), h, m in zip(held, a_hold, a_move):
            t = np.array([arc_pose_s(pose)])
            label = f"{choice.label} {pose_label(pose)} {kg:g} kg moving"
            try:     # None: no window fits there (the plan at or near rest)
                ident = (measure_moving_loop(choice, float(t[0]), kg, params, seed=seed,
                                             rms_V=rms_V) if window_fits(float(t[0])) else None)
            except DivergenceError as exc:
                ident = {}
                label += f": diverged: {exc}"
            if progress:
                progress(label)
            for c in h.cylinders:
                r = ident.get(c) if ident else None
                v = float(plan.rod_m(c, t, 1)[0]) * 1e3
                out.append({
                    "controller": choice.label, "cylinder": c, "pose": pose_label(pose),
                    "load_kg": kg, "rod_velocity_mm_s": v, "ms_hold": _finite(h.ms[c]),
                    "ms_moving": _finite(m.ms[c]), "zeta_first_hold": _finite(h.zeta_first),
                    "zeta_first_moving": _finite(m.zeta_first),
                    "omega_first_hold_rad_s": _finite(h.omega_first_rad_s),
                    "omega_first_moving_rad_s": _finite(m.omega_first_rad_s),
                    "stable_hold": h.stable, "stable_moving": m.stable,
                    "ms_hz_hold": _finite(h.ms_hz[c]), "ms_hz_moving": _finite(m.ms_hz[c]),
                    # both on the measured lines (no interpolation between them)
                    "ms_moving_identified": _finite(ms_on_lines(r.L)) if r else None,
                    "ms_moving_linear_on_lines":
                        _finite(ms_on_lines(linear_on_lines(m, c, r.freq_hz))) if r else None,
                    "ms_hz_moving_identified":
                        _finite(r.freq_hz[np.argmax(np.abs(1 / (1 + r.L)))]) if r else None,
                    "distortion_moving": _finite(r.distortion) if r else None,
                    "status_moving": (r.status if r else "diverged" if ident is not None
                                      else "no window"),
                    "guarded_modes_hz": (" ".join(f"{x:.2f}" for x in
                                                  r.info["guarded_modes_hz"]) if r else "")})
            m.freq_hz = m.L = None          # the responses are not kept beyond their rows
    return out


def _moving_section(rows) -> list[str]:
    def f(v, spec):
        return "—" if v is None else format(v, spec)
    lines = ["## Held and moving", "",
             "The loops from the linear model at each pose and load: held (dry friction off) "
             "and frozen in time while the rods move at the plan's speed (the lands at their "
             "pressure drops, the seals sliding); and identified in simulation while moving "
             "(a 3 s window centred on the pose: Ms over its lines, the linear model's over the "
             "same lines, the distortion the window leaves; the lines at the modes in the last "
             "column are not excited, so a peak there is the linear model's only).", "",
             "| controller | cylinder | pose | load (kg) | rod speed (mm/s) | Ms held | Ms "
             "moving | ζ first held | ζ first moving | Ms moving identified | linear on its "
             "lines | distortion | modes left out (Hz) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['controller']} | {r['cylinder']} | {r['pose']} | {r['load_kg']:g} | "
                     f"{r['rod_velocity_mm_s']:.1f} | {f(r['ms_hold'], '.3f')} | "
                     f"{f(r['ms_moving'], '.3f')} | {f(r['zeta_first_hold'], '.3f')} | "
                     f"{f(r['zeta_first_moving'], '.3f')} | "
                     f"{f(r['ms_moving_identified'], '.3f')} | "
                     f"{f(r['ms_moving_linear_on_lines'], '.3f')} | "
                     f"{f(r['distortion_moving'], '.2f')} | {r['guarded_modes_hz']} |")
    return lines + [""]


def run_margins(params: Params, controllers, poses, loads, out: Path, seed: int = 0,
                rms_V: float = DEFAULT_RMS_V, dry_friction: bool = False,
                make_plots: bool = True, plot_format: str = "png", progress=None,
                moving: bool = False) -> dict:
    """Measure and write the margins folder's files into ``out`` (a staged folder); return
    {"records", "files"} (and "moving": the moving records, with ``moving``)."""
    records, responses = margin_records(params, controllers, poses, loads, seed, rms_V,
                                        dry_friction, progress)
    files = [write_json(out / "margins.json", records),
             write_csv(out / "margins.csv", {k: [("" if r[k] is None else r[k])
                                                 for r in records] for k in MARGIN_COLUMNS})]
    moving_rows = (moving_records(params, controllers, poses, loads, seed, rms_V, progress)
                   if moving else [])
    if moving:
        files.append(write_csv(out / "moving.csv", {k: [("" if r[k] is None else r[k])
                                                        for r in moving_rows]
                                                    for k in MOVING_COLUMNS}))
    plot_names = []
    if make_plots:
        import os

        from rnmujoco.analysis.loop_plots import bode_figure, nyquist_figure
        from rnmujoco.analysis.plots import draw_jobs
        jobs = [(fn, (label, per_cyl), (f"{kind}-{file_label(label)}",))
                for label, per_cyl in responses.items() if any(per_cyl.values())
                for kind, fn in (("bode", bode_figure), ("nyquist", nyquist_figure))]
        drawn = draw_jobs(jobs, out, params, seed, plot_format, processes=os.cpu_count() or 1)
        files += drawn
        plot_names += [p.name for p in drawn]
    lines = ["# rnmujoco stability margins", "",
             f"Plant: {plant_label(params)}; poses {', '.join(pose_label(p) for p in poses)} of "
             f"the planned arc; loads {', '.join(f'{x:g}' for x in loads)} kg; multisine seed "
             f"{seed}, {rms_V:g} V RMS; seals' dry friction "
             f"{'kept' if dry_friction else 'left out'}.", "",
             *margins_section(records, "## Margins per controller, cylinder, pose and load"),
             "", *(_moving_section(moving_rows) if moving else [])]
    if plot_names:
        lines += ["## Plots", ""] + [f"![{n}]({n})" for n in plot_names] + [""]
    files.append(write_text(out / "report.md", "\n".join(lines)))
    write_manifest(out, files, params, seed, controllers=list(responses),
                   poses=[pose_label(p) for p in poses], loads_kg=list(loads), rms_V=rms_V,
                   dry_friction=dry_friction, moving=bool(moving))
    return {"records": records, "files": files, "moving": moving_rows}
