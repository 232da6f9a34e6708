"""How fast each optimiser gets there: for each built-in on the comparison training set, the
wall time and the evaluations CMA-ES (the default) and differential evolution take to reach a
part's training cost J within 1 % of a reference, DE at three times the budget, run once and
recorded (benchmarks/data/tune_reference.json).

    .venv/bin/python benchmarks/tune_convergence.py                  # the four built-ins
    .venv/bin/python benchmarks/tune_convergence.py --controllers pid --optimizers cma
    .venv/bin/python benchmarks/tune_convergence.py --make-reference # DE at 3x (~45 min)
    .venv/bin/python benchmarks/tune_convergence.py --optimizers cma,lq-cma,de
    make bench-tune                          # the four, CMA-ES and DE, JSON in out/

Each tuning runs as the documented command does (``tune(... start="physics")``, the budget
and restarts below, two worker processes); its history (the best complete cost after each
generation, per restart, against evaluations and the part's wall clock) gives the first point
within 1 % of the reference: per restart, and for the tuning (the later of its restarts, since
they run side by side). Printed with the host and its load average: on a shared machine the
wall clock says as much about the neighbours as about the code. ``--out FILE``: the figures as
JSON too.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from tune_bench import _load  # noqa: E402  (the load average line, as tune_bench prints it)

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "benchmarks" / "data" / "tune_reference.json"
BUDGET, RESTARTS, CASE = 120, 2, "comparison"


def _host() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()}, {os.cpu_count()} cores"
    except OSError:
        pass
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"


def _tune(controller: str, optimizer: str, budget: int, restarts: int, workers: int):
    from rnmujoco.experiments.tuning import tune
    from rnmujoco.params import load_params
    t0 = time.perf_counter()
    r = tune(load_params(), controller, budget, CASE, 0, workers, restarts=restarts,
             start="physics", optimizer=optimizer)
    return r, time.perf_counter() - t0


def _reach(history, target: float):
    """(evaluations, seconds) of a restart's first point at or below ``target``; None if
    never."""
    for n, t, best in history:
        if best <= target:
            return n, t
    return None


def make_reference(controllers, workers: int, toml_dir: Path) -> None:
    """DE at three times the budget per controller: its J, values and history into REFERENCE,
    and its tuned file (as ``tune --out`` writes it) into ``toml_dir``."""
    from rnmujoco.experiments.tuning import params_to_toml
    from rnmujoco.outputs import write_text          # whole or not at all
    ref = json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {}
    for c in controllers:
        r, wall = _tune(c, "de", 3 * BUDGET, RESTARTS, workers)
        toml_dir.mkdir(parents=True, exist_ok=True)
        write_text(toml_dir / f"{c}.toml", params_to_toml(r))
        ref[c] = {"optimizer": "de", "budget": 3 * BUDGET, "restarts": RESTARTS, "case": CASE,
                  "wall_s": round(wall, 1), "host": _host(), "load": _load(),
                  "parts": {"+".join(p.plants): {
                      "J": p.best.cost, "values": p.values, "restart_J": p.restart_costs,
                      # per restart: (evaluations, seconds into the part, best J so far)
                      "history": [[[n, round(t, 2), b] for n, t, b in h] for h in p.history]}
                      for p in r.parts}}
        REFERENCE.parent.mkdir(parents=True, exist_ok=True)
        write_text(REFERENCE, json.dumps(ref, indent=1, default=str) + "\n")
        print(f"{c}: reference DE {3 * BUDGET} x {RESTARTS}: "
              + "; ".join(f"{k} J {v['J']:.6g}" for k, v in ref[c]["parts"].items())
              + f" ({wall:.0f} s)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--controllers", default="pid,fuzzy-pid,adrc,tf-adrc")
    ap.add_argument("--optimizers", default="cma,de")
    ap.add_argument("--budget", type=int, default=BUDGET)
    ap.add_argument("--restarts", type=int, default=RESTARTS)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--make-reference", action="store_true")
    ap.add_argument("--reference-toml", default=str(ROOT / "out" / "tune-reference"),
                    help="where --make-reference writes the tuned files")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    controllers = [c for c in args.controllers.split(",") if c]
    print(f"host: {_host()}; load average {_load()}")
    if args.make_reference:
        make_reference(controllers, args.workers, Path(args.reference_toml))
        return
    if not REFERENCE.exists():
        raise SystemExit(f"no reference at {REFERENCE}: run with --make-reference first")
    ref = json.loads(REFERENCE.read_text())
    rows = []
    for c in controllers:
        if c not in ref:
            print(f"{c}: no reference recorded; skipped")
            continue
        for opt in args.optimizers.split(","):
            r, wall = _tune(c, opt, args.budget, args.restarts, args.workers)
            for p in r.parts:
                name = "+".join(p.plants)
                j_ref = ref[c]["parts"][name]["J"]
                reach = [_reach(h, 1.01 * j_ref) for h in p.history]
                both = (None if any(x is None for x in reach)
                        else (max(x[0] for x in reach), max(x[1] for x in reach)))
                spread = (max(p.restart_costs) / min(p.restart_costs) - 1.0) * 100.0
                row = {"controller": c, "optimizer": opt, "part": name, "J_ref": j_ref,
                       "J": p.best.cost, "restart_J": p.restart_costs,
                       "restart_spread_pct": spread, "reach_per_restart": reach,
                       "reach_evaluations": None if both is None else both[0],
                       "reach_s": None if both is None else round(both[1], 1),
                       "part_wall_s": round(p.history[0][-1][1], 1) if p.history[0] else None,
                       "stats": p.stats}
                rows.append(row)
                got = ("not within 1 %" if both is None else
                       f"within 1 % after {both[0]} evaluations per restart, {both[1]:.0f} s")
                print(f"{c} {opt} {name}: J {p.best.cost:.6g} (reference {j_ref:.6g}, "
                      f"{(p.best.cost / j_ref - 1) * 100:+.2f} %); restarts "
                      f"{', '.join(f'{x:.6g}' for x in p.restart_costs)} (spread {spread:.2f} %); "
                      f"{got}; {p.stats['rejected']} of {p.stats['candidates']} rejected, "
                      f"{p.stats['pruned']} pruned", flush=True)
            print(f"{c} {opt}: {wall:.0f} s wall in all; load average {_load()}", flush=True)
    if args.out:
        from rnmujoco.outputs import write_text          # whole or not at all
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        write_text(args.out, json.dumps({"host": _host(), "rows": rows}, indent=1, default=str)
                   + "\n")


if __name__ == "__main__":
    main()
