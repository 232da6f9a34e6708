"""The results tables of README and docs/results.md, computed from runs (so that every number
has a run).

    rnmujoco compare --case all --out out/compare-all
    rnmujoco compare --case arc --params params/adrc-start-fix.toml --no-plots --out out/startfix
    rnmujoco sweep --controllers all --case arc --load-kg 0,500,1000 --temperature-c 10,40,70 \
        --serial --no-plots --out out/sweep-osc
    .venv/bin/python benchmarks/results_tables.py out/compare-all out/startfix out/sweep-osc

Prints the "all cases at a glance" table (AC and DE averaged where not split), the arm's
oscillation and saturation table, the ADRC start-fix table (arc, mean of AC and DE: defaults ->
with the fix) and the oscillation metric over clamp-head loads and oil temperatures.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

CONTROLLERS = ["pid", "fuzzy-pid", "adrc", "tf-adrc"]   # plus any plug-in in the records


def _select(records, **kw):
    return [r for r in records if all(r[k] == v for k, v in kw.items())]


def _mean(records, key, absolute=False):
    values = [abs(r[key]) if absolute else r[key] for r in records if r[key] is not None]
    return float(np.mean(values)) if values else float("nan")


def glance(records) -> str:
    head = ("| controller | square: response ext / ret, AC (s) | square: max ss error (mm) | "
            "sine-load: max ss error (mm) | const-load-sine: RMS error (mm) | random-load: RMS / "
            "max error (mm) | arc: RMS error AC / DE (mm) | arc: velocity RMS error (mm/s) | "
            "arc: start jump (V) | arc: RMS jerk (m/s³) |\n" + "|---" * 10 + "|")
    rows = [head]
    for c in CONTROLLERS:
        sq = _select(records, case="square", controller=c, cylinder="AC")
        ext = _select(sq, direction="extension")[0]["response_time_s"]
        ret = _select(sq, direction="retraction")[0]["response_time_s"]
        rl = _select(records, case="random-load", controller=c)
        arc = {r["cylinder"]: r for r in _select(records, case="arc", controller=c)}
        arcs = list(arc.values())
        rows.append(
            f"| `{c}` | {ext:.2f} / {ret:.2f} "
            f"| {_mean(_select(records, case='square', controller=c), 'max_ss_error_mm', True):.2f} "
            f"| {_mean(_select(records, case='sine-load', controller=c), 'max_ss_error_mm', True):.2f} "
            f"| {_mean(_select(records, case='const-load-sine', controller=c), 'rms_error_mm'):.2f} "
            f"| {_mean(rl, 'rms_error_mm'):.2f} / {_mean(rl, 'max_ss_error_mm', True):.2f} "
            f"| {arc['AC']['rms_error_mm']:.2f} / {arc['DE']['rms_error_mm']:.2f} "
            f"| {_mean(arcs, 'vel_rms_error_mm_s'):.2f} | {_mean(arcs, 'start_du_peak_V'):.2f} "
            f"| {_mean(arcs, 'rms_jerk_m_s3'):.1f} |")
    return "\n".join(rows)


def start_fix(records, fixed) -> str:
    rows = ["| | start jump (V) | RMS jerk (m/s³) | velocity RMS error (mm/s) | RMS error (mm) |",
            "|---|---|---|---|---|"]
    for c in ("adrc", "tf-adrc"):
        a = _select(records, case="arc", controller=c)
        b = _select(fixed, case="arc", controller=c)
        cells = [f"{_mean(a, k):.{d}f} → {_mean(b, k):.{d}f}" for k, d in
                 (("start_du_peak_V", 2), ("rms_jerk_m_s3", 1), ("vel_rms_error_mm_s", 2),
                  ("rms_error_mm", 2))]
        rows.append(f"| `{c}` | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def arm_table(records) -> str:
    rows = ["| controller | arc RMS error AC / DE (mm) | osc_vel_rms_mm_s AC / DE | DE at the "
            "valve limit (% of the arc) | DE out of the limit |", "|---|---|---|---|---|"]
    for c in CONTROLLERS:
        arc = {r["cylinder"]: r for r in _select(records, case="arc", controller=c)}
        sat = arc["DE"]["u_sat_pct"]
        rows.append(f"| `{c}` | {arc['AC']['rms_error_mm']:.2f} / {arc['DE']['rms_error_mm']:.2f} "
                    f"| {arc['AC']['osc_vel_rms_mm_s']:.2f} / {arc['DE']['osc_vel_rms_mm_s']:.2f} "
                    f"| {sat:.2f} | {100 - sat:.2f} % |")
    return "\n".join(rows)


def osc_over_conditions(sweep_csv: Path) -> str:
    """osc_vel_rms_mm_s (max of AC, DE) per controller over load x temperature, from a sweep."""
    import csv
    rows = list(csv.DictReader(open(sweep_csv)))
    loads = sorted({float(r["load_kg"]) for r in rows})
    temps = sorted({float(r["temperature_c"]) for r in rows})
    head = "| controller | " + " | ".join(f"{kg:g} kg, {t:g} °C" for kg in loads for t in temps)
    out = [head + " |", "|---" * (1 + len(loads) * len(temps)) + "|"]
    for c in CONTROLLERS:
        cells = []
        for kg in loads:
            for t in temps:
                r = [x for x in rows if x["controller"] == c and float(x["load_kg"]) == kg
                     and float(x["temperature_c"]) == t][0]
                v = max(float(r["osc_vel_rms_mm_s_AC"] or "nan"),
                        float(r["osc_vel_rms_mm_s_DE"] or "nan"))
                cells.append(f"**{v:.2f}**" if v > 2.0 else f"{v:.2f}")
        out.append(f"| `{c}` | " + " | ".join(cells) + " |")
    return "\n".join(out)


def headline(records) -> str:
    """The README's results table: arc tracking, oscillation and DE saturation, bench errors."""
    head = ("| controller | arc: RMS error AC / DE (mm) | arc: oscillation `osc_vel_rms_mm_s` "
            "AC / DE (mm/s) | arc: DE at the ±333 V limit (% of time) | square: max ss error "
            "(mm) | random load: RMS error (mm) | const load: RMS error (mm) |\n" + "|---" * 7
            + "|")
    out = [head]
    for c in CONTROLLERS:
        arc = {r["cylinder"]: r for r in _select(records, case="arc", controller=c)}
        if not arc:
            continue
        cells = [f"{arc['AC']['rms_error_mm']:.2f} / {arc['DE']['rms_error_mm']:.2f}",
                 f"{arc['AC']['osc_vel_rms_mm_s']:.2f} / {arc['DE']['osc_vel_rms_mm_s']:.2f}",
                 f"{arc['DE']['u_sat_pct']:.2f}",
                 f"{_mean(_select(records, case='square', controller=c), 'max_ss_error_mm', True):.2f}",
                 f"{_mean(_select(records, case='random-load', controller=c), 'rms_error_mm'):.2f}",
                 f"{_mean(_select(records, case='const-load-sine', controller=c), 'rms_error_mm'):.2f}"]
        out.append(f"| `{c}` | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main() -> None:
    compare_dir = Path(sys.argv[1] if len(sys.argv) > 1 else "out/compare-all")
    fix_dir = Path(sys.argv[2] if len(sys.argv) > 2 else "out/startfix")
    sweep_dir = Path(sys.argv[3] if len(sys.argv) > 3 else "out/sweep-osc")
    records = json.loads((compare_dir / "metrics.json").read_text())
    CONTROLLERS.extend(c for c in dict.fromkeys(r["controller"] for r in records)
                       if c not in CONTROLLERS)
    print(headline(records))
    print()
    print(glance(records))
    print()
    print(arm_table(records))
    if (fix_dir / "metrics.json").exists():
        print()
        print(start_fix(records, json.loads((fix_dir / "metrics.json").read_text())))
    if (sweep_dir / "sweep.csv").exists():
        print()
        print(osc_over_conditions(sweep_dir / "sweep.csv"))


if __name__ == "__main__":
    main()
