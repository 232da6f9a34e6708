"""``rnmujoco margins``: each controller's loop identified in closed loop at held poses of
the arc: gain, phase and modulus margins, Bode and Nyquist plots."""

from __future__ import annotations

import time
from pathlib import Path

from rnmujoco.commands.arguments import (
    add_common,
    add_overload,
    add_plot_options,
    finite,
    int_range,
    params_from,
)
from rnmujoco.commands.console import note_first_compile, progress_bar, warn
from rnmujoco.errors import UserError, one_line

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("margins", help="each controller's loop margins (GM, PM, crossover, "
                                       "Ms) measured in closed loop, per pose and load")
    p.add_argument("--controllers", default="all",
                   help="comma list of pid, fuzzy-pid, adrc, tf-adrc, all, and plug-ins "
                        "PATH.py:NAME or package.module:NAME (default %(default)s)")
    p.add_argument("--poses", default=None,
                   help="held poses of the planned arc: start, middle, target (0, 5, 10 s) or "
                        "times on the arc in s, comma-separated (default start,middle,target; "
                        "with --moving 2.5,5,15)")
    p.add_argument("--load-kg", default="0,500,1000", metavar="KG[,KG...]",
                   help="clamp-head loads in kg, comma-separated (default %(default)s)")
    p.add_argument("--seed", type=int_range("seed", 0, 2 ** 32 - 1), default=0,
                   help="seed of the multisine's phases (default %(default)s)")
    p.add_argument("--amplitude-v", type=finite("amplitude", 0.0, lo_open=True),
                   default=0.05, metavar="V",
                   help="RMS of the multisine added at each valve command, V (default "
                        "%(default)s: inside the valve's underlap)")
    p.add_argument("--dry-friction", action="store_true",
                   help="keep the seals' dry friction (default: left out, as a linear analysis "
                        "must; with it the result depends on the amplitude)")
    p.add_argument("--moving", action="store_true",
                   help="also each pose's loops while the rods move at the plan's speed: the "
                        "linear model frozen in time and the loop identified in simulation "
                        "over a 3 s window, beside the held ones (moving.csv)")
    p.add_argument("--out", default="out/margins", help="output folder (default %(default)s)")
    add_plot_options(p, "the Bode and Nyquist plots", "skip the plots")
    add_overload(p)
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from rnmujoco.experiments.comparison import resolve_controllers
    from rnmujoco.experiments.margins import MOVING_POSES, parse_loads, parse_poses, run_margins
    from rnmujoco.outputs import staged_output_dir
    from rnmujoco.simulation.scenarios import check_arm_load
    controllers = resolve_controllers(args.controllers)
    pose_text = args.poses or (MOVING_POSES if args.moving else "start,middle,target")
    poses, loads = parse_poses(pose_text), parse_loads(args.load_kg)
    if args.amplitude_v > 10.0:
        raise UserError(f"--amplitude-v {args.amplitude_v:g} is not allowed; allowed: up to "
                        "10 V RMS (a small-signal test)")
    params = params_from(args)
    for kg in loads:
        check_arm_load(params, kg)
    note_first_compile()
    from rnmujoco._preload import preload
    # the margins (python-control) and the plots (matplotlib) load while the loops simulate
    preload("control", *(() if args.no_plots else ("matplotlib.pyplot",)))
    bar = progress_bar(len(controllers) * len(poses) * len(loads) * (2 if args.moving else 1),
                       "margins")
    log = []

    def progress(label):
        if "diverged" in label:
            log.append(label)
        bar.set_postfix_str(label[:40])
        bar.update(1)

    t0 = time.perf_counter()
    out = Path(args.out)
    with staged_output_dir(out) as stage:
        summary = run_margins(params, [c.spec or c for c in controllers], poses, loads, stage,
                              args.seed, args.amplitude_v, args.dry_friction,
                              make_plots=not args.no_plots, plot_format=args.plot_format,
                              progress=progress, moving=args.moving)
    bar.close()
    recs = summary["records"]
    print(f"{len(recs) // 2} measurements in {time.perf_counter() - t0:.1f} s; wrote "
          f"{len(summary['files']) + 1} files to {out} (report: {out / 'report.md'})")
    for r in recs:          # what a loop did (oscillating, distorted): a result, on stdout
        if r["status"] not in ("ok", "diverged"):
            print(f"  {r['controller']} {r['cylinder']} {r['pose']} {r['load_kg']:g} kg: "
                  f"{r['status']}")
    failed = [f"{r['controller']} {r['cylinder']} {r['pose']} {r['load_kg']:g} kg: diverged"
              for r in recs if r["status"] == "diverged"]
    failed += [f"{r['controller']} {r['cylinder']} {r['pose']} {r['load_kg']:g} kg moving: "
               "diverged" for r in summary["moving"] if r["status_moving"] == "diverged"]
    if failed or log:       # a run that stopped (a plug-in that raised, a diverging loop)
        warn(f"{len(failed)} measurement(s) diverged (their rows say so):", *failed,
             *(one_line(line)[:200] for line in log))
    return 3 if failed else 0
