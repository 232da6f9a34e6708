"""Print the plant's verification figures quoted in the README (the tests assert the bounds).

    .venv/bin/python benchmarks/plant_checks.py

Each check compares the simulator with something it did not compute itself: the algebraic
steady state (scipy fsolve, equations written out in tests/test_plant_physics.py), the
linearised natural frequency, MuJoCo's inverse dynamics, and a run at half the time step.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from rnmujoco.analysis import verification as V  # noqa: E402
from rnmujoco.params import default_params  # noqa: E402
from rnmujoco.physics.hydraulics import (  # noqa: E402
    leakage_coefficient_m3_s_Pa,
    natural_frequency_rad_s,
    paper_natural_frequency_rad_s,
    valve_underlap_mA,
)
from rnmujoco.physics.oil import at_temperature  # noqa: E402
from rnmujoco.physics.plant import BenchPlant  # noqa: E402
from test_plant_physics import _open_loop_arm, _open_loop_bench, _steady_velocity  # noqa: E402


def main() -> None:
    p = default_params()
    h = p.hydraulics
    print(f"A1 = {h.area_cap_m2:.5f} m^2, A2 = {h.area_rod_m2:.5f} m^2, R = {h.area_ratio:.3f}")
    print("steady bench speed (DE, no load, seal friction off), simulated vs algebraic steady "
          "state:")
    for u in (40.0, 120.0, -120.0, -300.0):
        plant = BenchPlant(p.replace("friction", enabled=0), "DE")
        plant.reset(0.02 if u > 0 else plant.stroke_m("DE") - 0.02)
        for _ in range(int(3.0 / plant.dt)):
            plant.step(u)
        ref = _steady_velocity(h, p.bench.damping_N_s_m, h.amplifier_gain_mA_V * u)[0]
        print(f"  u = {u:+6.0f} V: {plant.velocity_m_s() * 1e3:8.3f} mm/s vs {ref * 1e3:8.3f} mm/s "
              f"({(plant.velocity_m_s() / ref - 1) * 100:+.3f} %)")
    print("closed-valve ringing (AC bench, leakage and seal friction off) vs linearised wh:")
    for frac in (0.25, 0.5, 0.75):
        plant = BenchPlant(p.replace("friction", enabled=0), "AC", leakage=False)
        s = plant.stroke_m("AC")
        plant.reset(frac * s)
        ys = []
        for k in range(int(0.25 / plant.dt)):
            plant.step(0.0, 1000.0 if k * plant.dt < 0.002 else 0.0)
            ys.append(plant.position_m())
        v = np.diff(ys)
        cr = np.flatnonzero((v[:-1] < 0) & (v[1:] >= 0)) * plant.dt
        w = 2 * math.pi / np.mean(np.diff(cr[1:]))
        wl = natural_frequency_rad_s(h, s, frac * s, p.bench.mass_kg)
        wp = paper_natural_frequency_rad_s(h, s, frac * s, p.bench.mass_kg)
        print(f"  y = {frac:.2f} stroke: {w:7.1f} rad/s vs linearised {wl:7.1f} ({(w / wl - 1) * 100:+.2f} %)"
              f", paper eq 18 form {wp:7.1f} ({(w / wp - 1) * 100:+.2f} %)")
    print("time-step halving (2 s open-loop responses), max difference / travel:")
    dt = p.simulation.timestep_s
    a, b = _open_loop_bench(p, dt), _open_loop_bench(p, dt / 2)
    print(f"  bench AC: {np.max(np.abs(a - b)) / np.ptp(b) * 100:.3f} %")
    a, b = _open_loop_arm(p, dt), _open_loop_arm(p, dt / 2)
    for k, c in enumerate(("AC", "DE")):
        print(f"  arm {c}:   {np.max(np.abs(a[:, k] - b[:, k])) / np.ptp(b[:, k]) * 100:.3f} %")
    print("leak and valve null (the physical plant):")
    print(f"  piston leak {leakage_coefficient_m3_s_Pa(h):.2g} m^3/(s Pa) = "
          f"{V.leak_flow_L_min(p, 1e7):.3f} L/min at 100 bar; valve null leakage "
          f"{h.valve_null_leakage_L_min:g} L/min at {h.valve_null_leakage_dp_Pa / 1e5:g} bar "
          f"(underlap {valve_underlap_mA(h):.2f} mA = {valve_underlap_mA(h) / h.current_limit_mA * 100:.2f} % "
          f"of the spool travel); return line charged to {h.tank_pressure_Pa / 1e6:g} MPa")
    print("creep with the valves closed, 10 s:")
    for c in ("AC", "DE"):
        print(f"  bench {c}, no load: {V.bench_creep_mm_s(p, c):+.4f} mm/s (limit 0.1)")
    for temp in (40.0, 70.0):
        for load in (500.0, 1000.0):
            ac, de = V.arm_creep_mm_s(at_temperature(p, temp), load)
            print(f"  arm {load:6.0f} kg at {temp:.0f} degC: AC {ac:+.3f} mm/s, DE {de:+.3f} mm/s "
                  "(limit 1)")
    print("hydraulic damping ratio zeta_h: linearised vs log decrement of the simulated ringing "
          "(AC bench, valve closed, dry friction off, viscous seal friction on):")
    for frac in (0.25, 0.5, 0.75):
        sim, lin = V.ringing_damping(V.without_dry_friction(p), "AC", frac)
        print(f"  y = {frac:.2f} stroke: zeta_h {lin.zeta:.4f} linearised, {sim.zeta:.4f} simulated "
              f"({(sim.zeta / lin.zeta - 1) * 100:+.1f} %); {lin.omega_rad_s:.0f} rad/s")
    sim, lin = V.ringing_damping(p.replace("friction", enabled=0), "AC", 0.5)
    print(f"  without seal friction (valve null + piston leak + By only): zeta_h {lin.zeta:.4f} "
          f"linearised, {sim.zeta:.4f} simulated")
    print("arm modes with the valves closed (rad/s: head swing, 1st and 2nd hydraulic mode):")
    for load in (0.0, 500.0, 1000.0):
        modes = V.arm_modes_on_arc(p, load)
        print(f"  {load:6.0f} kg: " + "; ".join(
            f"{name} {w[0]:.1f} / {w[1]:.1f} / {w[2]:.1f}" for name, w in modes.items()))
    print("static holding at the planned pose (arc at t = 0, 5, 10 s; slow PI loop settled, "
          "dry friction off) vs MuJoCo inverse dynamics:")
    q = V.without_dry_friction(p)
    for load in (0.0, 500.0, 1000.0):
        for t in (0.0, 5.0, 10.0):
            err, got, need = V.static_holding_at_planned_pose(q, load, t)
            print(f"  load {load:6.0f} kg, t = {t:4.1f} s: settled {np.max(np.abs(err)) * 1e3:.4f} mm "
                  f"from the plan; AC {got[0] / 1e3:8.2f} kN vs {need[0] / 1e3:8.2f} kN "
                  f"({(got[0] / need[0] - 1) * 100:+.3f} %), DE {got[1] / 1e3:8.2f} kN vs "
                  f"{need[1] / 1e3:8.2f} kN ({(got[1] / need[1] - 1) * 100:+.3f} %)")
    min_pressures(p)


def min_pressures(p) -> None:
    """Lowest chamber pressure on the default arc with every controller (tuned defaults)."""
    from rnmujoco.simulation.runner import run_scenario
    from rnmujoco.simulation.scenarios import make_scenario
    h = p.hydraulics
    print(f"lowest chamber pressure on the default arc ({p.arm.clamp_head_load_kg:g} kg); "
          f"return line {h.tank_pressure_Pa / 1e6:g} MPa, cavitation floor 0 MPa:")
    for c in ("pid", "fuzzy-pid", "adrc", "tf-adrc"):
        rec = run_scenario(make_scenario("arc", None, p.simulation.control_period_s, 0,
                                         p.arm.clamp_head_load_kg), c, p)
        lows = {cyl: min(rec.data[cyl]["p1_Pa"].min(), rec.data[cyl]["p2_Pa"].min()) / 1e6
                for cyl in rec.cylinders}
        print(f"  {c:9s}: AC {lows['AC']:.3f} MPa, DE {lows['DE']:.3f} MPa")


if __name__ == "__main__":
    main()
