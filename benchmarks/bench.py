"""rnmujoco benchmark: prints the figures the README quotes, measured side by side in one run.

    make bench            # or: .venv/bin/python benchmarks/bench.py [--quick]

Figures: machine; bare mj_step of the arm (us); one closed-loop physics step of the arm with both
cylinders' hydraulics and each controller (us, and the ratio to bare stepping); the real-time
factor of a whole 20 s arc run (set-up and recording included); one compiled fuzzy evaluation vs
one scikit-fuzzy compute() (us, ratio); one call of each controller (us); a 256-load sweep of the
arc batched with mujoco.batch (us per simulated step) beside bare batched stepping of the same
models and beside the serial loop; the wall time of `rnmujoco compare --case all`.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
import timeit

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from rnmujoco import fuzzy  # noqa: E402
from rnmujoco.controllers import CONTROLLERS, make_controller  # noqa: E402
from rnmujoco.params import default_params  # noqa: E402
from rnmujoco.plant import ArmPlant  # noqa: E402
from rnmujoco.runner import make_loop, run_scenario  # noqa: E402
from rnmujoco.simulation import run_loop  # noqa: E402
from rnmujoco.scenarios import make_scenario  # noqa: E402


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def best_of(fn, number, repeat=5) -> float:
    """Best per-call time in seconds over ``repeat`` batches (least disturbed by the other
    processes of a shared machine)."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the compare --case all timing")
    args = ap.parse_args()
    params = default_params()
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"mujoco {mujoco.__version__}")
    dt = params.simulation.timestep_s
    print(f"physics step {dt * 1e3:g} ms, control period {params.simulation.control_period_s * 1e3:g} ms")

    # bare stepping of the same model
    plant = ArmPlant(params)
    m, d = plant.m, plant.d
    bare = best_of(lambda: mujoco.mj_step(m, d), 2000)
    print(f"bare mj_step (arm): {bare * 1e6:.2f} us")

    # closed-loop physics step per controller (controller at 1 kHz, 2 physics steps per tick):
    # the loop alone, then the whole run (plant set-up, recording) for the real-time factor
    sc = make_scenario("arc", None, params.simulation.control_period_s, 0,
                       params.arm.clamp_head_load_kg)
    n_phys = len(sc.t_s) * round(params.simulation.control_period_s / dt)
    for name in CONTROLLERS:
        run_scenario(sc, name, params, record_terms=False)      # compile / warm caches
        loop_s, whole_s = [], []
        for _ in range(3):
            lp = make_loop(sc, name, params)
            t0 = time.perf_counter()
            run_loop(lp)
            loop_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_scenario(sc, name, params, record_terms=False)
            whole_s.append(time.perf_counter() - t0)
        per_step = min(loop_s) / n_phys
        wall = min(whole_s)
        print(f"closed-loop arc, {name:9s}: {per_step * 1e6:6.2f} us per physics step "
              f"({per_step / bare:4.2f} x bare), whole 20 s arc run in {wall:.3f} s = "
              f"{sc.duration_s / wall:6.1f} x real time")

    # fuzzy surfaces vs scikit-fuzzy
    surf = fuzzy.tf_adrc_surface()
    t_surf = best_of(lambda: surf(0.31, 0.27, 0.66), 20000)
    from skfuzzy import control as ctrl
    sim = ctrl.ControlSystemSimulation(fuzzy.tf_adrc_system())
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 1, (30, 3))
    t0 = time.perf_counter()
    for p in pts:
        sim.input["e"], sim.input["r"], sim.input["a"] = p
        sim.compute()
    t_sk = (time.perf_counter() - t0) / len(pts)
    print(f"TF-ADRC fuzzy module: compiled surface {t_surf * 1e6:.2f} us, scikit-fuzzy compute() "
          f"{t_sk * 1e3:.2f} ms per evaluation: {t_sk / t_surf:,.0f} x faster")
    psurf = fuzzy.fuzzy_pid_surfaces()
    t_psurf = best_of(lambda: psurf(0.7, -1.3), 20000)
    psim = ctrl.ControlSystemSimulation(fuzzy.fuzzy_pid_system())
    t0 = time.perf_counter()
    for p in rng.uniform(-3, 3, (10, 2)):
        psim.input["e"], psim.input["ec"] = p
        psim.compute()
    t_psk = (time.perf_counter() - t0) / 10
    print(f"fuzzy PID tables: compiled surface {t_psurf * 1e6:.2f} us, scikit-fuzzy compute() "
          f"{t_psk * 1e3:.2f} ms: {t_psk / t_psurf:,.0f} x faster")

    # one controller call
    for name in CONTROLLERS:
        c = make_controller(name, params)
        c.reset(0.1)
        state = {"k": 0}

        def call():
            state["k"] += 1
            c(0.1 + 1e-4 * np.sin(state["k"] * 1e-3), 0.1, 1e-3)
        print(f"controller {name:9s}: {best_of(call, 20000) * 1e6:.2f} us per call")

    batched_sweep(params, 64 if args.quick else 256, 2.0 if args.quick else sc.duration_s)

    if not args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "rnmujoco.cli", "compare", "--case", "all",
                            "--out", tmp], check=True, capture_output=True)
            print(f"rnmujoco compare --case all (36 runs + plots + report): "
                  f"{time.perf_counter() - t0:.1f} s wall")


def batched_sweep(params, nsim: int, duration_s: float) -> None:
    """A load sweep of the arc (TF-ADRC, loads 0-1000 kg) batched with mujoco.batch, against
    bare batched stepping of the same models and against the serial loop."""
    import dataclasses

    import mujoco.batch

    from rnmujoco.batch import BatchedLoop
    n = int(round(duration_s / params.simulation.control_period_s)) + 1
    scs = []
    for kg in np.linspace(0.0, 1000.0, nsim):
        s = make_scenario("arc", None, params.simulation.control_period_s, 0, float(kg))
        scs.append(dataclasses.replace(
            s, t_s=s.t_s[:n], reference_m={c: v[:n] for c, v in s.reference_m.items()},
            reference_vel_m_s={c: v[:n] for c, v in s.reference_vel_m_s.items()}))
    n_sub = round(params.simulation.control_period_s / params.simulation.timestep_s)
    sim_steps = nsim * n * n_sub
    t0 = time.perf_counter()
    loops = [make_loop(s, "tf-adrc", params) for s in scs]
    batch = BatchedLoop(loops)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = batch.run()
    closed = (time.perf_counter() - t0) / sim_steps
    t0 = time.perf_counter()
    for _ in range(n * n_sub):          # the same batch, bindings and models, no control
        batch.batch.step(stage=mujoco.mjtStage.mjSTAGE_VEL)
    bare_b = (time.perf_counter() - t0) / sim_steps
    t0 = time.perf_counter()
    for s in scs[:8]:
        run_loop(make_loop(s, "tf-adrc", params))
    serial = (time.perf_counter() - t0) / (8 * n * n_sub)
    ok = sum(1 for r in out if not isinstance(r, Exception))
    print(f"batched sweep, {nsim} loads x {duration_s:g} s arc, TF-ADRC, "
          f"{batch.batch.nthread} threads: {closed * 1e6:.2f} us per simulated step, "
          f"bare batched stepping {bare_b * 1e6:.2f} us ({closed / bare_b:.2f} x bare batched); "
          f"serial compiled loop {serial * 1e6:.2f} us per step (set-up included); "
          f"batch set-up {setup:.1f} s; {ok}/{nsim} runs complete")


if __name__ == "__main__":
    main()
