"""``rnmujoco tune``: one controller tuned with a fixed budget on a training set (CMA-ES or
differential evolution, the margins as a constraint), written as a TOML file that
``--params`` accepts; ``--evaluate``: the given parameters' cost alone, per run and term."""

from __future__ import annotations

import time

from rnmujoco.commands.arguments import add_common, finite, int_range
from rnmujoco.commands.console import note_first_compile, progress_bar
from rnmujoco.errors import UserError
from rnmujoco.outputs import file_label

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    from rnmujoco.control.controllers import CONTROLLERS
    from rnmujoco.experiments.tuning import (
        AGGREGATES,
        DEFAULT_OPTIMIZER,
        MIN_ZETA,
        OPTIMISERS,
        PRUNE_FACTOR,
        STARTS,
        TRAINING_CASES,
    )
    p = sub.add_parser("tune", help="tune one controller with a global optimiser (equal budget, "
                                    "the margins as a constraint), or --evaluate its cost")
    p.add_argument("--controller", required=True, metavar="NAME",
                   help=f"{', '.join(CONTROLLERS)}, or a plug-in PATH.py:NAME / "
                        "package.module:NAME that declares a search_space")
    p.add_argument("--evaluate", action="store_true",
                   help="print the training cost of the parameters as given (defaults, "
                        "--params, a plug-in's values; with --start physics: the "
                        "physics-based values) per run and per cost term, and their "
                        "pre-check; no optimisation, no file")
    p.add_argument("--budget", type=int_range("budget", 10, 100000), default=120,
                   help="evaluations per restart and training part (default %(default)s)")
    p.add_argument("--case", choices=list(TRAINING_CASES), default="arc-loads",
                   help="training set: comparison (the shipped defaults': the hold case on "
                        "the low-friction plants and one on the nominal plant, the arc at "
                        "0/500/1000 kg on the nominal "
                        "and the soft plant for the arm, square and random-load for the bench, "
                        "tuned one after the other), arc-loads, arc-robust or arc (the arm's "
                        "[controllers.NAME]), a bench case (the bench's "
                        "[controllers.NAME.bench]), square+arc one set for both (default "
                        "%(default)s)")
    p.add_argument("--start", choices=list(STARTS), default="current",
                   help="where the search starts: current (the parameters as given) or "
                        "physics (the engineered form's physics-based values, "
                        "docs/controllers.md; a plug-in's physics_start) (default %(default)s)")
    p.add_argument("--optimizer", choices=list(OPTIMISERS), default=DEFAULT_OPTIMIZER,
                   help="cma (CMA-ES, pycma) or de (scipy's differential evolution) "
                        "(default %(default)s)")
    p.add_argument("--aggregate", choices=list(AGGREGATES), default="mean",
                   help="cost over a part: the mean or the worst of its runs' costs "
                        "(default %(default)s)")
    p.add_argument("--prune-factor", type=finite("prune factor", 0.0), default=PRUNE_FACTOR,
                   metavar="F",
                   help="stop a candidate's runs once its cost so far exceeds F x the best "
                        "complete cost (CMA-ES; 0: off; default %(default)s)")
    p.add_argument("--no-precheck", action="store_true",
                   help="run every candidate before judging its linear margins (the "
                        "reference: the same result, more runs)")
    p.add_argument("--min-zeta", type=finite("min zeta", 0.0), default=MIN_ZETA,
                   help="the arm's closed-loop first-mode damping a candidate must keep "
                        "(linear model; 0: not required) (default %(default)s)")
    p.add_argument("--moving-margins", action="store_true",
                   help="also require Ms <= 2 at the arm's 9 moving points (the linear model "
                        "frozen in time at the plan's speed; default: the 9 held points only)")
    p.add_argument("--seed", type=int_range("seed", 0, 2 ** 32 - 1), default=0,
                   help="optimiser and training-case seed (default %(default)s)")
    p.add_argument("--restarts", type=int_range("restarts", 1, 100), default=1,
                   help="independent optimiser runs (seeds SEED, SEED+1, ...) of --budget "
                        "evaluations each, side by side on the workers; the best is kept "
                        "(default %(default)s)")
    p.add_argument("--workers", type=int_range("workers", 1, 64), default=None,
                   help="local processes evaluating (candidate, training run) tasks; 1: this "
                        "process (default 2)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="evaluate the tasks on this Dask scheduler instead, e.g. "
                        "tcp://10.0.0.5:8786")
    p.add_argument("--keys", default=None, metavar="K[,K...]",
                   help="tune only these parameters (e.g. omega_o_rad_s,omega_c_rad_s); the "
                        "others keep their given values (default: the whole search space)")
    p.add_argument("--out", default=None,
                   help="TOML file to write (default out/tuned-<controller>.toml)")
    add_common(p)
    p.set_defaults(func=run)


def _print_parts(parts, which: str) -> None:
    from rnmujoco.experiments.tuning import terms_table
    for part in parts:
        c = part.best if which == "best" else part.start
        print(f"  {'+'.join(part.plants)} part: J {c.cost:.10g} ({c.status})")
        for line in terms_table(part, which):
            print(line)


def run(args) -> int:
    from rnmujoco.control.controllers.plugins import resolve_controller
    from rnmujoco.experiments.tuning import evaluate, params_to_toml, training_parts, tune
    from rnmujoco.outputs import check_writable_file, write_text
    from rnmujoco.params import load_params
    label = resolve_controller(args.controller).label     # a bad name or plug-in: exit 2 now
    if args.scheduler is not None and args.workers is not None:
        raise UserError(f"--workers {args.workers} and --scheduler both given; allowed: one of "
                        "them (the cluster's workers evaluate with --scheduler)")
    if 0 < args.prune_factor < 1:
        raise UserError(f"--prune-factor {args.prune_factor:g} is not allowed; allowed: 0 "
                        "(off) or a number >= 1")
    params = load_params(args.params)
    note_first_compile()
    workers = 2 if args.workers is None else args.workers
    t0 = time.perf_counter()
    if args.evaluate:
        ev = evaluate(params, args.controller, args.case, args.seed, args.aggregate, workers,
                      args.scheduler, args.start, args.min_zeta,
                      args.moving_margins)
        print(f"{label}: training cost J ({args.aggregate} over {args.case}, {args.start} "
              f"values) {ev.cost:.10g} ({time.perf_counter() - t0:.0f} s)")
        _print_parts(ev.parts, "best")
        return 0
    out = check_writable_file(args.out or f"out/tuned-{file_label(label)}.toml", (".toml",))
    n_parts = len(training_parts(args.case))
    bar = progress_bar(args.budget * args.restarts * n_parts, f"tune {label}")
    last = [0]

    def progress(n):
        bar.update(n - last[0])
        last[0] = n

    keys = [k.strip() for k in args.keys.split(",") if k.strip()] if args.keys else None
    result = tune(params, args.controller, args.budget, args.case, args.seed, workers,
                  progress, restarts=args.restarts, keys=keys, aggregate=args.aggregate,
                  scheduler=args.scheduler, optimizer=args.optimizer, start=args.start,
                  precheck=not args.no_precheck, prune_factor=args.prune_factor,
                  min_zeta=args.min_zeta, moving_margins=args.moving_margins)
    bar.close()
    write_text(out, params_to_toml(result))
    print(f"{label}: training cost J ({args.aggregate} over {args.case}) "
          f"{result.start_cost:.10g} -> {result.best_cost:.10g} after {result.evaluations} "
          f"evaluations ({time.perf_counter() - t0:.0f} s); wrote {out}")
    for part in result.parts:
        s = part.stats
        print(f"  {'+'.join(part.plants)} part: J {part.start.cost:.10g} -> "
              f"{part.best.cost:.10g}; per restart {', '.join(f'{c:.6g}' for c in part.restart_costs)}; "
              f"{s['candidates']} candidates: {s['rejected']} rejected by the pre-check, "
              f"{s['pruned']} pruned, {s['runs']} runs")
        for k, v in part.values.items():
            print(f"    {k} = {v:.6g}" if isinstance(v, float) else f"    {k} = {v}")
    print("the tuned values' cost per run and term:")
    _print_parts(result.parts, "best")
    return 0
