"""The results tables of README and docs/results.md, computed from the runs of
benchmarks/regenerate_results.sh (so that every number has a run).

    .venv/bin/python benchmarks/results_tables.py OUT      (OUT: the script's folder, out/)

Reads OUT/compare-all, OUT/compare-published, OUT/compare-drill-floor (metrics.json),
OUT/sweep-nominal, OUT/sweep-soft, OUT/sweep-drill-floor (sweep.csv), OUT/margins
(margins.csv) and prints one markdown section per table.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

BUILTINS = ["pid", "fuzzy-pid", "adrc", "tf-adrc"]


def _select(records, **kw):
    return [r for r in records if all(r.get(k) == v for k, v in kw.items())]


def _controllers(records):
    seen = list(dict.fromkeys(r["controller"] for r in records))
    return [c for c in BUILTINS if c in seen] + [c for c in seen if c not in BUILTINS]


def _f(x, fmt=".2f"):
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def _mean(records, key, absolute=False):
    v = [abs(r[key]) if absolute else r[key] for r in records if r.get(key) is not None]
    return float(np.mean(v)) if v else float("nan")


def arc_table(records, margins=None) -> str:
    """The arc at the run's load: RMS, oscillation, slow-band error, saturation, and (given
    the margins records) the worst GM / PM / Ms over the two cylinders at the middle pose."""
    head = ("| controller | arc RMS error AC / DE (mm) | osc AC / DE (mm/s) | slow AC / DE (mm) "
            "| DE at the valve limit (%) |")
    sep = "|---|---|---|---|---|"
    if margins is not None:
        head += " GM (dB) | PM (deg) | Ms |"
        sep += "---|---|---|"
    rows = [head, sep]
    arc = _select(records, case="arc")
    for c in _controllers(arc):
        r = {x["cylinder"]: x for x in _select(arc, controller=c)}
        bad = "" if all(x["complete"] for x in r.values()) else " †"
        row = (f"| `{c}`{bad} | {_f(r['AC']['rms_error_mm'], '.3f')} / "
               f"{_f(r['DE']['rms_error_mm'], '.3f')} | {_f(r['AC']['osc_vel_rms_mm_s'])} / "
               f"{_f(r['DE']['osc_vel_rms_mm_s'])} | {_f(r['AC']['slow_error_rms_mm'], '.3f')} / "
               f"{_f(r['DE']['slow_error_rms_mm'], '.3f')} | {_f(r['DE']['u_sat_pct'])} |")
        if margins is not None:
            m = [x for x in margins if x["controller"] == c and x["pose"] == "middle"]
            bad = sorted({x["status"] for x in m} - {"ok"})
            if bad:         # no margins of a loop that oscillates by itself (or diverged)
                rows.append(row + f" {', '.join(bad)} † | — | — |")
                continue
            gm = min((x["gm_db"] for x in m if x["gm_db"] is not None),
                     default=math.inf if m else None)
            pm = min((x["pm_deg"] for x in m if x["pm_deg"] is not None), default=None)
            ms = max((x["ms"] for x in m if x["ms"] is not None), default=None)
            gm_cell = "∞" if gm == math.inf else _f(gm, ".1f")
            row += f" {gm_cell} | {_f(pm, '.0f')} | {_f(ms, '.2f')} |"
        rows.append(row)
    return "\n".join(rows)


def bench_table(records) -> str:
    head = ("| controller | square: response ext / ret, AC (s) | square: max ss error (mm) | "
            "sine-load: max ss error (mm) | const-load-sine: RMS (mm) | random-load: RMS / max "
            "error (mm) |\n|---|---|---|---|---|---|")
    rows = [head]
    for c in _controllers(_select(records, case="square")):
        sq = _select(records, case="square", controller=c, cylinder="AC")
        ext = _select(sq, direction="extension")
        ret = _select(sq, direction="retraction")
        rl = _select(records, case="random-load", controller=c)
        rows.append(
            f"| `{c}` | {_f(ext[0]['response_time_s'] if ext else None)} / "
            f"{_f(ret[0]['response_time_s'] if ret else None)} "
            f"| {_f(_mean(_select(records, case='square', controller=c), 'max_ss_error_mm', True), '.3f')} "  # noqa: E501
            f"| {_f(_mean(_select(records, case='sine-load', controller=c), 'max_ss_error_mm', True), '.3f')} "  # noqa: E501
            f"| {_f(_mean(_select(records, case='const-load-sine', controller=c), 'rms_error_mm'), '.3f')} "  # noqa: E501
            f"| {_f(_mean(rl, 'rms_error_mm'), '.3f')} / "
            f"{_f(_mean(rl, 'max_ss_error_mm', True), '.3f')} |")
    return "\n".join(rows)


def sweep_table(rows) -> str:
    """The arc over clamp-head loads: RMS AC / DE and oscillation AC / DE per load, and the
    worst of each over the loads."""
    loads = sorted({float(r["load_kg"]) for r in rows})
    head = "| controller | " + " | ".join(f"{kg:g} kg: RMS AC / DE (mm), osc (mm/s)"
                                        for kg in loads) + " | worst RMS / osc |"
    out = [head, "|---" * (len(loads) + 2) + "|"]
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    ctrls = [c for c in BUILTINS if c in ctrls] + [c for c in ctrls if c not in BUILTINS]
    for c in ctrls:
        cells, worst_rms, worst_osc = [], 0.0, 0.0
        for kg in loads:
            r = next(x for x in rows if x["controller"] == c and float(x["load_kg"]) == kg)
            if r["status"] != "ok":
                cells.append(f"{r['status']} †")
                worst_rms = worst_osc = math.inf
                continue
            v = {k: float(r[k]) for k in ("rms_error_mm_AC", "rms_error_mm_DE",
                                          "osc_vel_rms_mm_s_AC", "osc_vel_rms_mm_s_DE")}
            cells.append(f"{v['rms_error_mm_AC']:.3f} / {v['rms_error_mm_DE']:.3f}, "
                         f"{max(v['osc_vel_rms_mm_s_AC'], v['osc_vel_rms_mm_s_DE']):.2f}")
            worst_rms = max(worst_rms, v["rms_error_mm_AC"], v["rms_error_mm_DE"])
            worst_osc = max(worst_osc, v["osc_vel_rms_mm_s_AC"], v["osc_vel_rms_mm_s_DE"])
        out.append(f"| `{c}` | " + " | ".join(cells) + f" | {worst_rms:.3f} / {worst_osc:.2f} |")
    return "\n".join(out)


def margins_table(records) -> str:
    """Worst GM / PM / Ms over the two cylinders, per controller, pose and load."""
    poses = list(dict.fromkeys(r["pose"] for r in records))
    loads = sorted({r["load_kg"] for r in records})
    head = "| controller | pose | " + " | ".join(f"{kg:g} kg: GM dB / PM° / Ms"
                                                for kg in loads) + " |"
    out = [head, "|---|---|" + "---|" * len(loads)]
    for c in _controllers(records):
        for pose in poses:
            cells = []
            for kg in loads:
                m = [r for r in records if r["controller"] == c and r["pose"] == pose
                     and r["load_kg"] == kg]
                if any(r["status"] == "oscillating" for r in m):
                    hz = max(r["oscillation_hz"] or 0.0 for r in m)
                    mm = max(r["oscillation_mm"] or 0.0 for r in m)
                    cells.append(f"oscillating {hz:.1f} Hz ±{mm:.2f} mm †")
                    continue
                if any(r["status"] != "ok" for r in m):
                    cells.append(", ".join(sorted({r["status"] for r in m})) + " †")
                    continue
                # the worst finite GM (None: no phase crossover in the band, infinite)
                gm = min((r["gm_db"] for r in m if r["gm_db"] is not None), default=math.inf)
                cells.append(f"{_f(gm, '.1f') if math.isfinite(gm) else '∞'} / "
                             f"{min(r['pm_deg'] for r in m):.0f} / "
                             f"{max(r['ms'] for r in m):.2f}")
            out.append(f"| `{c}` | {pose} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def _read_csv(path: Path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _margin_rows(path: Path):
    rows = json.loads(path.read_text())
    return rows["records"] if isinstance(rows, dict) else rows


def main(out: Path) -> None:
    margins = _margin_rows(out / "margins" / "margins.json") \
        if (out / "margins" / "margins.json").exists() else None
    plugin_margins = _margin_rows(out / "margins-plugins" / "margins.json") \
        if (out / "margins-plugins" / "margins.json").exists() else []
    sections = [
        ("Default plant, arc at 500 kg (compare-all)", lambda: arc_table(
            json.loads((out / "compare-all" / "metrics.json").read_text()),
            [m for m in margins + plugin_margins if m["load_kg"] == 500.0]
            if margins else None)),
        ("Default plant, bench cases (compare-all)", lambda: bench_table(
            json.loads((out / "compare-all" / "metrics.json").read_text()))),
        ("Published forms, arc (compare-published)", lambda: arc_table(
            json.loads((out / "compare-published" / "metrics.json").read_text()))),
        ("Published forms, bench (compare-published)", lambda: bench_table(
            json.loads((out / "compare-published" / "metrics.json").read_text()))),
        ("Nominal plant over loads (sweep-nominal)", lambda: sweep_table(
            _read_csv(out / "sweep-nominal" / "sweep.csv"))),
        ("Soft plant over loads (sweep-soft)", lambda: sweep_table(
            _read_csv(out / "sweep-soft" / "sweep.csv"))),
        ("Drill-floor preset over loads (sweep-drill-floor)", lambda: sweep_table(
            _read_csv(out / "sweep-drill-floor" / "sweep.csv"))),
        ("Drill-floor preset, bench (compare-drill-floor)", lambda: bench_table(
            json.loads((out / "compare-drill-floor" / "metrics.json").read_text()))),
        ("Margins (margins)", lambda: margins_table(margins)),
        ("Margins of two plug-in examples (margins-plugins)", lambda: margins_table(
            _margin_rows(out / "margins-plugins" / "margins.json"))),
    ]
    for title, make in sections:
        try:
            table = make()
        except (OSError, KeyError, StopIteration, TypeError) as exc:
            print(f"## {title}\n\n(not available: {type(exc).__name__} {exc})\n")
            continue
        print(f"## {title}\n\n{table}\n")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: results_tables.py OUT")
    main(Path(sys.argv[1]))
