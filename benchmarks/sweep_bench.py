"""Runs per second of a 64-run sweep (4 controllers x 16 clamp-head loads, 20 s arc), four ways:

* in this process, batched (mujoco.batch, one task of 64 runs);
* in this process, one run after another (the compiled serial loop);
* a Dask LocalCluster of 2 single-threaded worker processes, batched tasks of 32 runs;
* one fresh Python process per run (``rnmujoco sweep`` with one load), the way a shell loop
  over runs would do it.

    .venv/bin/python benchmarks/sweep_bench.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from rnmujoco.experiments.sweep import run_sweep, sweep_specs  # noqa: E402
from rnmujoco.params import default_params  # noqa: E402

CONTROLLERS = ["pid", "fuzzy-pid", "adrc", "tf-adrc"]
LOADS = [1000.0 * i / 15 for i in range(16)]


def main() -> None:
    params = default_params()
    specs = sweep_specs("arc", CONTROLLERS, LOADS, [40.0], 1, False)
    run_sweep(params, specs[:2], tempfile.mkdtemp(), make_plots=False)   # warm caches
    ways = [("in-process, batched (1 task of 64)", dict(batch_size=64)),
            ("in-process, serial", dict(batched=False)),
            ("Dask LocalCluster, 2 workers, batched tasks of 32", dict(processes=2, batch_size=32))]
    for label, kw in ways:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            s = run_sweep(params, specs, tmp, make_plots=False, **kw)
            wall = time.perf_counter() - t0
        print(f"{label}: {len(specs)} runs in {wall:.1f} s = {len(specs) / wall:.2f} runs/s "
              f"({s['failed']} diverged)")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for s in specs:
            subprocess.run([sys.executable, "-m", "rnmujoco.cli", "sweep", "--controllers",
                            s.controller, "--load-kg", f"{s.load_kg:.6g}", "--no-plots",
                            "--out", os.path.join(tmp, s.run_id)], check=False,
                           capture_output=True)
        wall = time.perf_counter() - t0
    print(f"one process per run: {len(specs)} runs in {wall:.1f} s = {len(specs) / wall:.2f} "
          f"runs/s")


if __name__ == "__main__":
    main()
