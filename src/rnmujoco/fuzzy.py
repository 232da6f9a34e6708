"""Fuzzy inference: defined with scikit-fuzzy (the reference), evaluated through compiled surfaces.

Two Mamdani systems, both with triangular sets, min for AND, max aggregation and centroid
defuzzification (scikit-fuzzy's defaults):

* TF-ADRC module (SPEC §4): inputs the scaled magnitudes of the error, its rate and its
  acceleration on [0, 1] with sets S, M, L; output o on [0, 1] with sets VS, S, M, L, VL;
  27 rules from ``data/tf_adrc_rules.csv``.
* Fuzzy PID: inputs e and ec on [-3, 3] with seven sets NB..PB; outputs dKp, dKi, dKd on [-3, 3];
  49 rules each from ``data/fuzzy_pid_rules.csv``.

One scikit-fuzzy ``compute()`` costs milliseconds, far too slow for a 1 kHz loop. So each system
is evaluated once on a regular grid (array inputs, one call) and interpolated (trilinear /
bilinear) in the loop. The grids are cached in memory and on disk (keyed by the rule table, the
set definitions, the grid size and the scikit-fuzzy version).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = [
    "TF_INPUT_SETS", "TF_OUTPUT_SETS", "PID_SETS", "tf_adrc_rules", "fuzzy_pid_rules",
    "tf_adrc_system", "fuzzy_pid_system", "GridSurface3", "GridSurface2",
    "tf_adrc_surface", "fuzzy_pid_surfaces",
]

# --- set definitions (triangles: a, b, c) ---------------------------------------------------
TF_INPUT_SETS = {"S": (0.0, 0.0, 0.5), "M": (0.0, 0.5, 1.0), "L": (0.5, 1.0, 1.0)}
TF_OUTPUT_SETS = {"VS": (0.0, 0.0, 0.25), "S": (0.0, 0.25, 0.5), "M": (0.25, 0.5, 0.75),
                  "L": (0.5, 0.75, 1.0), "VL": (0.75, 1.0, 1.0)}
PID_SETS = {name: (c - 1.0, c, c + 1.0) for name, c in
            zip(("NB", "NM", "NS", "ZO", "PS", "PM", "PB"), range(-3, 4))}
PID_SETS["NB"] = (-3.0, -3.0, -2.0)
PID_SETS["PB"] = (2.0, 3.0, 3.0)

TF_UNIVERSE_POINTS = 201     # discretisation of scikit-fuzzy's universes (reference)
PID_UNIVERSE_POINTS = 241
TF_GRID = 51                 # compiled grid points per input: 0.73 % max error (tests: < 1 %)
PID_GRID = 151                # 0.59 % max error on dKd (tests: < 1 %)


def _read_rules(name: str) -> list[dict[str, str]]:
    text = resources.files("rnmujoco").joinpath(f"data/{name}").read_text()
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    return list(csv.DictReader(lines))


@lru_cache(maxsize=1)
def tf_adrc_rules() -> tuple[tuple[str, str, str, str], ...]:
    rows = tuple((r["e"], r["r"], r["a"], r["o"]) for r in _read_rules("tf_adrc_rules.csv"))
    combos = {(e, r, a) for e, r, a, _ in rows}
    if len(rows) != 27 or len(combos) != 27:
        raise ValueError("tf_adrc_rules.csv must hold the 27 combinations of S/M/L exactly once")
    return rows


@lru_cache(maxsize=1)
def fuzzy_pid_rules() -> tuple[tuple[str, str, str, str, str], ...]:
    rows = tuple((r["e"], r["ec"], r["dkp"], r["dki"], r["dkd"])
                 for r in _read_rules("fuzzy_pid_rules.csv"))
    if len(rows) != 49 or len({(e, ec) for e, ec, *_ in rows}) != 49:
        raise ValueError("fuzzy_pid_rules.csv must hold the 49 combinations of NB..PB once")
    return rows


# --- scikit-fuzzy reference systems ---------------------------------------------------------
def tf_adrc_system():
    """The TF-ADRC fuzzy module as a scikit-fuzzy ControlSystem (inputs e, r, a; output o)."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl
    u = np.linspace(0.0, 1.0, TF_UNIVERSE_POINTS)
    ins = {n: ctrl.Antecedent(u, n) for n in ("e", "r", "a")}
    out = ctrl.Consequent(u, "o", defuzzify_method="centroid")
    for v in ins.values():
        for s, abc in TF_INPUT_SETS.items():
            v[s] = fuzz.trimf(u, list(abc))
    for s, abc in TF_OUTPUT_SETS.items():
        out[s] = fuzz.trimf(u, list(abc))
    rules = [ctrl.Rule(ins["e"][e] & ins["r"][r] & ins["a"][a], out[o])
             for e, r, a, o in tf_adrc_rules()]
    return ctrl.ControlSystem(rules)


def fuzzy_pid_system():
    """The self-tuning PID's fuzzy system (inputs e, ec; outputs dkp, dki, dkd)."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl
    u = np.linspace(-3.0, 3.0, PID_UNIVERSE_POINTS)
    e = ctrl.Antecedent(u, "e")
    ec = ctrl.Antecedent(u, "ec")
    outs = {n: ctrl.Consequent(u, n, defuzzify_method="centroid") for n in ("dkp", "dki", "dkd")}
    for v in (e, ec, *outs.values()):
        for s, abc in PID_SETS.items():
            v[s] = fuzz.trimf(u, list(abc))
    rules = []
    for re_, rec, kp, ki, kd in fuzzy_pid_rules():
        rules.append(ctrl.Rule(e[re_] & ec[rec], (outs["dkp"][kp], outs["dki"][ki],
                                                  outs["dkd"][kd])))
    return ctrl.ControlSystem(rules)


def reference_compute(system, **inputs) -> dict[str, np.ndarray]:
    """scikit-fuzzy's own answer (arrays or scalars), inputs clipped to the universes."""
    from skfuzzy import control as ctrl
    sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=True)
    for k, v in inputs.items():
        sim.input[k] = v
    sim.compute()
    return dict(sim.output)


# --- compiled surfaces ---------------------------------------------------------------------
class GridSurface3:
    """Trilinear interpolation of values on a regular grid over [lo, hi]^3 (inputs clipped);
    compiled (:func:`rnmujoco.kernels.grid3`)."""

    def __init__(self, values: np.ndarray, lo: float, hi: float):
        self.values = np.ascontiguousarray(values, dtype=float)
        self.n = values.shape[0]
        self.lo, self.hi = float(lo), float(hi)
        self.flat = self.values.ravel()

    def __call__(self, x: float, y: float, z: float) -> float:
        from .kernels import grid3
        return grid3(self.flat, self.n, self.lo, self.hi, float(x), float(y), float(z))

    def evaluate(self, x, y, z) -> np.ndarray:
        """Vectorised version (for tests and batches)."""
        from scipy.interpolate import RegularGridInterpolator
        g = np.linspace(self.lo, self.hi, self.n)
        f = RegularGridInterpolator((g, g, g), self.values)
        pts = np.clip(np.column_stack([np.ravel(x), np.ravel(y), np.ravel(z)]), self.lo, self.hi)
        return f(pts).reshape(np.shape(x))


class GridSurface2:
    """Bilinear interpolation of several outputs on a regular grid over [lo, hi]^2; compiled
    (:func:`rnmujoco.kernels.grid2`)."""

    def __init__(self, values: np.ndarray, lo: float, hi: float):
        # values: (n, n, n_out)
        self.values = np.ascontiguousarray(values, dtype=float)
        self.n = values.shape[0]
        self.n_out = values.shape[2]
        self.lo, self.hi = float(lo), float(hi)
        self.flat = self.values.ravel()
        self._out = np.zeros(self.n_out)

    def __call__(self, x: float, y: float) -> tuple[float, ...]:
        from .kernels import grid2
        grid2(self.flat, self.n, self.n_out, self.lo, self.hi, float(x), float(y), self._out)
        return tuple(float(v) for v in self._out)


def _cache_dir() -> Path:
    root = os.environ.get("RNMUJOCO_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "rnmujoco")
    return Path(root)


def _key(kind: str, grid: int) -> str:
    import skfuzzy
    blob = json.dumps({"kind": kind, "grid": grid, "skfuzzy": skfuzzy.__version__,
                       "tf_rules": tf_adrc_rules() if kind == "tf" else None,
                       "pid_rules": fuzzy_pid_rules() if kind == "pid" else None,
                       "sets": [TF_INPUT_SETS, TF_OUTPUT_SETS, PID_SETS],
                       "universe": [TF_UNIVERSE_POINTS, PID_UNIVERSE_POINTS]}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _cached_grid(kind: str, grid: int, build) -> np.ndarray:
    path = _cache_dir() / f"{kind}-surface-{_key(kind, grid)}.npy"
    try:
        return np.load(path)
    except (OSError, ValueError):
        pass
    values = build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.npy")
        np.save(tmp, values)
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only home only costs a rebuild next time
    return values


@lru_cache(maxsize=4)
def tf_adrc_surface(grid: int = TF_GRID) -> GridSurface3:
    """The TF-ADRC fuzzy module compiled to a grid^3 trilinear surface of the centroid o."""
    def build():
        g = np.linspace(0.0, 1.0, grid)
        e, r, a = np.meshgrid(g, g, g, indexing="ij")
        out = reference_compute(tf_adrc_system(), e=e.ravel(), r=r.ravel(), a=a.ravel())
        return np.asarray(out["o"], dtype=float).reshape(grid, grid, grid)
    return GridSurface3(_cached_grid("tf", grid, build), 0.0, 1.0)


@lru_cache(maxsize=4)
def fuzzy_pid_surfaces(grid: int = PID_GRID) -> GridSurface2:
    """The fuzzy PID's three outputs (dKp, dKi, dKd) compiled to one bilinear grid surface."""
    def build():
        g = np.linspace(-3.0, 3.0, grid)
        e, ec = np.meshgrid(g, g, indexing="ij")
        out = reference_compute(fuzzy_pid_system(), e=e.ravel(), ec=ec.ravel())
        return np.stack([np.asarray(out[k], dtype=float).reshape(grid, grid)
                         for k in ("dkp", "dki", "dkd")], axis=-1)
    return GridSurface2(_cached_grid("pid", grid, build), -3.0, 3.0)


def tf_output_range() -> tuple[float, float]:
    """Centroid range of the TF output (all-VS to all-VL), for relative error statements."""
    s = tf_adrc_surface()
    return float(np.min(s.values)), float(np.max(s.values))


def centroid_at_rest() -> float:
    """TF module output at zero error, rate and acceleration (o is never 0: VS has area)."""
    return float(tf_adrc_surface()(0.0, 0.0, 0.0))

