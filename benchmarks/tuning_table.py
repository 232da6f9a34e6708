"""The tuning table of docs/tuning.md from the files `rnmujoco tune --out` wrote: per
controller its training cost (start -> tuned, per restart), every tuned value beside its search
bounds (how far inside, in decades for log-scaled keys, as a fraction of the range for linear
ones), and b0 / Kv beside the physical value.

    .venv/bin/python benchmarks/tuning_table.py out/tune/pid.toml out/tune/adrc.toml ...
"""

from __future__ import annotations

import math
import re
import sys
import tomllib
from pathlib import Path

import rnmujoco
from rnmujoco.control.design import nominal_velocity_gain_per_V
from rnmujoco.experiments.tuning import _tuned_space


def _inside(v: float, lo: float, hi: float, log: bool) -> float:
    """The distance of v from the nearer bound, as a fraction of the range."""
    if log:
        v, lo, hi = math.log10(v), math.log10(lo), math.log10(hi)
    return min(v - lo, hi - v) / (hi - lo)


def row(path: Path) -> str:
    text = path.read_text()
    doc = tomllib.loads(text)
    case = re.search(r"--case (\S+)", text).group(1)
    if "plugins" in doc:            # a plug-in example: its own search space (b0 if it has one)
        spec = re.search(r"rnmujoco tune --controller (\S+) --case", text).group(1)
        label = next(iter(doc["plugins"]))
        return _row(text, label, spec, case, doc["plugins"][label])
    controller = next(iter(doc["controllers"]))
    return _row(text, controller, controller, case, doc["controllers"][controller])


def _row(text, label, controller, case, values) -> str:
    cost = re.search(r"start ([0-9.]+) -> tuned ([0-9.]+) \((\d+) closed-loop evaluations\); "
                     r"per restart: ([0-9., ]+)", text)
    params = rnmujoco.load_params()
    space, start = _tuned_space(params, controller, case, None)
    cells = []
    worst = 1.0
    for k, (lo, hi, log) in space.items():
        v = float(values[k])
        d = _inside(v, lo, hi, log)
        floor = lo == 0.0 and not log and d < 0.01     # a gain at 0: the term unused
        if not floor:
            worst = min(worst, d)
        note = " (≈ 0, the term's floor)" if floor else " **at bound**" if d < 0.01 else ""
        cells.append(f"{k} {v:.4g} [{lo:.3g}, {hi:.3g}]{note}")
    b0 = nominal_velocity_gain_per_V(params.hydraulics)
    scale = values.get("b0_scale", values.get("kv_scale"))
    gain = "—" if scale is None else f"{scale * b0:.4f} ({scale:.3f} × {b0:.4f})"
    return (f"| `{label}` | {cost.group(1)} → {cost.group(2)} | {cost.group(4)} | "
            f"{cost.group(3)} | {'; '.join(cells)} | {gain} | {worst:.2f} |")


def main(paths) -> None:
    print("| controller | J start → tuned | J per restart (seeds 0, 1, 2) | evaluations | tuned "
          "values [search bounds] | b0 or Kv, V/s per V (tuned × physical) | nearest bound "
          "(fraction of range) |\n|---|---|---|---|---|---|---|")
    for p in paths:
        print(row(Path(p)))


if __name__ == "__main__":
    main(sys.argv[1:])
