"""Fuzzy inference: defined once here, evaluated exactly by compiled Mamdani kernels, checked
against scikit-fuzzy (the reference).

Two Mamdani systems, both with triangular sets, min for AND, max aggregation and centroid
defuzzification (scikit-fuzzy's defaults):

* TF-ADRC module (docs/controllers.md): inputs the scaled magnitudes of the error, its rate and its
  acceleration on [0, 1] with sets S, M, L; output o on [0, 1] with sets VS, S, M, L, VL;
  27 rules from ``data/tf_adrc_rules.csv``.
* Fuzzy PID: inputs e and ec on [-3, 3] with seven sets NB..PB; outputs dKp, dKi, dKd on [-3, 3];
  49 rules each from ``data/fuzzy_pid_rules.csv``.

One scikit-fuzzy ``compute()`` costs milliseconds, far too slow for a 1 kHz loop. The compiled
kernels (:func:`rnmujoco.control.fuzzy.tf_fuzzy`, :func:`rnmujoco.control.fuzzy.pid_fuzzy`) do the same
inference on the same sets: triangle memberships, min for AND and implication, max aggregation,
and the centroid of the aggregate, integrated exactly (it is piecewise linear), in 0.2-0.3 us per
call. Both systems' sets form chains (only neighbours overlap), so an input activates two sets
at most, only the 8 (TF) or 4 (PID) rules they meet are visited, and the aggregate between two
output peaks has a closed-form area and moment. They agree with scikit-fuzzy within its
sampling of the universe (201 and 241 points; tests), so nothing is interpolated and nothing
has to be built or cached before the first run.
"""

from __future__ import annotations

import csv
from functools import lru_cache
from importlib import resources

import numpy as np
from numba import njit

__all__ = [
    "TF_INPUT_SETS", "TF_OUTPUT_SETS", "PID_SETS", "tf_adrc_rules", "fuzzy_pid_rules",
    "tf_adrc_system", "fuzzy_pid_system", "reference_compute", "MamdaniTF", "MamdaniPID",
    "tf_adrc_system_compiled", "fuzzy_pid_system_compiled", "tf_output_range",
    "centroid_at_rest",
]

# --- set definitions (triangles: a, b, c) ---------------------------------------------------
TF_INPUT_SETS = {"S": (0.0, 0.0, 0.5), "M": (0.0, 0.5, 1.0), "L": (0.5, 1.0, 1.0)}
TF_OUTPUT_SETS = {"VS": (0.0, 0.0, 0.25), "S": (0.0, 0.25, 0.5), "M": (0.25, 0.5, 0.75),
                  "L": (0.5, 0.75, 1.0), "VL": (0.75, 1.0, 1.0)}
PID_SETS = {name: (c - 1.0, c, c + 1.0) for name, c in
            zip(("NB", "NM", "NS", "ZO", "PS", "PM", "PB"), range(-3, 4))}
PID_SETS["NB"] = (-3.0, -3.0, -2.0)
PID_SETS["PB"] = (2.0, 3.0, 3.0)

TF_UNIVERSE_POINTS = 201     # samples of the universes (the set vertices lie on samples)
PID_UNIVERSE_POINTS = 241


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


# --- compiled systems ----------------------------------------------------------------------
def _universe(lo: float, hi: float, n: int) -> np.ndarray:
    return np.linspace(lo, hi, n)


def _sets_array(sets: dict[str, tuple[float, float, float]]) -> list[float]:
    return [v for abc in sets.values() for v in abc]


class MamdaniTF:
    """The TF-ADRC module as a compiled system: ``flat`` is the array the kernel reads, ``n``
    the universe size; calling it evaluates o(e, r, a) exactly (inputs clipped to [0, 1])."""

    def __init__(self):
        self.n = TF_UNIVERSE_POINTS
        names_in, names_out = list(TF_INPUT_SETS), list(TF_OUTPUT_SETS)
        table = np.zeros((3, 3, 3))
        for e, r, a, o in tf_adrc_rules():
            table[names_in.index(e), names_in.index(r), names_in.index(a)] = names_out.index(o)
        self.flat = np.concatenate([[self.n], _universe(0.0, 1.0, self.n),
                                    _sets_array(TF_INPUT_SETS), _sets_array(TF_OUTPUT_SETS),
                                    table.ravel(), [float(is_chain(TF_OUTPUT_SETS)),
                                                    float(is_chain(TF_INPUT_SETS))],
                                    np.zeros(TF_SCRATCH)]).astype(float)

    def __call__(self, e: float, r: float, a: float) -> float:
        return float(tf_fuzzy(self.flat, float(e), float(r), float(a)))


class MamdaniPID:
    """The fuzzy PID's three tables as one compiled system; calling it gives (dKp, dKi, dKd)
    at (e, ec), inputs clipped to [-3, 3]."""

    def __init__(self):
        self.n = PID_UNIVERSE_POINTS
        names = list(PID_SETS)
        table = np.zeros((7, 7, 3))
        for e, ec, kp, ki, kd in fuzzy_pid_rules():
            table[names.index(e), names.index(ec)] = [names.index(kp), names.index(ki),
                                                      names.index(kd)]
        self.flat = np.concatenate([[self.n], _universe(-3.0, 3.0, self.n),
                                    _sets_array(PID_SETS), table.ravel(),
                                    [float(is_chain(PID_SETS)), float(is_chain(PID_SETS))],
                                    np.zeros(PID_SCRATCH)]).astype(float)
        self._out = np.zeros(3)

    def __call__(self, e: float, ec: float) -> tuple[float, float, float]:
        pid_fuzzy(self.flat, float(e), float(ec), self._out)
        return tuple(float(v) for v in self._out)


@lru_cache(maxsize=1)
def tf_adrc_system_compiled() -> MamdaniTF:
    """The TF-ADRC fuzzy module, compiled (shared by every controller)."""
    return MamdaniTF()


@lru_cache(maxsize=1)
def fuzzy_pid_system_compiled() -> MamdaniPID:
    """The fuzzy PID's tables, compiled (shared by every controller)."""
    return MamdaniPID()


@lru_cache(maxsize=1)
def tf_output_range() -> tuple[float, float]:
    """Range of the TF output o over its inputs (at rest: all VS; all inputs large: VL), from an
    11^3 scan; for normalising o and for relative error statements."""
    f = tf_adrc_system_compiled()
    g = np.linspace(0.0, 1.0, 11)
    vals = [f(e, r, a) for e in g for r in g for a in g]
    return float(min(vals)), float(max(vals))


def centroid_at_rest() -> float:
    """TF module output at zero error, rate and acceleration (o is never 0: VS has area)."""
    return tf_adrc_system_compiled()(0.0, 0.0, 0.0)


def set_occupancy(x) -> dict[str, float]:
    """Fraction of the samples of a scaled TF input (clipped to [0, 1]) whose strongest set is
    S, M or L: shows whether an input spans its sets or sits in one."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    names = list(TF_INPUT_SETS)
    mu = np.array([[tri(v, *TF_INPUT_SETS[n]) for n in names] for v in x])
    best = np.argmax(mu, axis=1) if len(x) else np.array([], dtype=int)
    return {n: float(np.mean(best == k)) if len(x) else float("nan") for k, n in enumerate(names)}


# ---------------------------------------------------------------- compiled inference
# A Mamdani system is one flat float64 array (built by rnmujoco.fuzzy): the number n of universe
# samples, the n samples, the triangles (a, b, c) of the input sets, of the output sets, the
# rule table (output set index per combination of input sets, row-major), whether the output
# sets form a chain (:func:`is_chain`: the centroid's closed form), whether the input sets do
# (then an input activates two neighbouring sets at most, and only their rules are visited),
# then scratch. Evaluation is exact,
# the same arithmetic as scikit-fuzzy: triangle memberships, AND = min, implication = min,
# aggregation = max, and the centroid of the sampled aggregate (skfuzzy.defuzzify.centroid).
@njit(cache=True, inline="always")
def _sort_head(x, n):
    """Sort x[:n] in place, ascending (insertion sort: a few to a few dozen values)."""
    for i in range(1, n):
        v = x[i]
        j = i - 1
        while j >= 0 and x[j] > v:
            x[j + 1] = x[j]
            j -= 1
        x[j + 1] = v


@njit(cache=True, inline="always")
def tri(x, a, b, c):
    """Triangular membership (a = b or b = c make a shoulder), as skfuzzy.trimf."""
    if x < a or x > c:
        return 0.0
    if x == b:
        return 1.0
    if x < b:
        return (x - a) / (b - a)
    return (c - x) / (c - b)


def is_chain(sets: dict[str, tuple[float, float, float]]) -> bool:
    """True if the triangles form a chain: peaks b_0 < b_1 < ..., each set running from its
    left neighbour's peak to its right neighbour's (shoulders at both ends). Then only
    neighbours overlap, and the aggregate between two peaks depends on those two sets alone."""
    t = list(sets.values())
    peaks = [b for _, b, _ in t]
    if any(p >= q for p, q in zip(peaks, peaks[1:])):
        return False
    for k, (a, b, c) in enumerate(t):
        left = peaks[k - 1] if k > 0 else b
        right = peaks[k + 1] if k < len(t) - 1 else b
        if a != left or c != right:
            return False
    return True


def centroid_work_size(n_sets: int) -> int:
    """Scratch floats :func:`mamdani_centroid` needs for ``n_sets`` output sets."""
    return 5 * 3 * n_sets + 64 + 3 * n_sets * 3 * n_sets


@njit(cache=True, inline="always")
def _chain_interval(a, b):
    """Area and first moment over t in [0, 1] of f(t) = max(min(a, 1 - t), min(b, t)), the
    aggregate between two neighbouring peaks of a chain (clip levels a, b), in closed form. The
    falling side g = min(a, 1 - t) and the rising side h = min(b, t) cross at the level
    min(a, b, 1/2), at t*; f is g before t* and h after it, and each is linear in two pieces.
    Written in 1 - t on g's falling piece, so that nothing cancels when a is small."""
    if a <= b:
        ts = a if a < 0.5 else 0.5
    else:
        ts = 1.0 - b if b < 0.5 else 0.5
    k = 1.0 - a                        # g: flat at a on [0, k], then 1 - t
    if ts <= k:
        area = a * ts
        mom = 0.5 * a * ts * ts
    else:
        u = 1.0 - ts                   # integral of (1 - s) and s (1 - s) over [k, ts]
        area = a * k + 0.5 * (a * a - u * u)
        mom = 0.5 * a * k * k + 0.5 * (a * a - u * u) - (a * a * a - u * u * u) / 3.0
    if ts >= b:                        # h: t on [0, b], then flat at b
        area += b * (1.0 - ts)
        mom += 0.5 * b * (1.0 - ts) * (1.0 + ts)
    else:
        area += 0.5 * (b * b - ts * ts) + b * (1.0 - b)
        mom += (b * b * b - ts * ts * ts) / 3.0 + 0.5 * b * (1.0 - b) * (1.0 + b)
    return area, mom


@njit(cache=True, inline="always")
def _chain_centroid(sys, sets, n_sets, alpha, at):
    """:func:`mamdani_centroid` for a chain of sets (:func:`is_chain`), clip levels
    ``alpha[at:at + n_sets]`` (an offset, not a slice: a view costs an atomic reference count
    in the 1 kHz loop). Only neighbours overlap, so between the peaks c_k, c_k+1 (t = (x - c_k)
    / w) the aggregate depends on those two sets' clip levels alone and is integrated in closed
    form (:func:`_chain_interval`)."""
    sum_a = 0.0
    sum_ma = 0.0
    for k in range(n_sets - 1):
        a = alpha[at + k]
        b = alpha[at + k + 1]
        if a <= 0.0 and b <= 0.0:
            continue
        c0 = sys[sets + 3 * k + 1]
        w = sys[sets + 3 * (k + 1) + 1] - c0
        area, mom = _chain_interval(a, b)
        sum_a += w * area
        sum_ma += w * (c0 * area + w * mom)
    return sum_ma / max(sum_a, 2.220446049250313e-16)


@njit(cache=True)
def mamdani_centroid(sys, n, sets, n_sets, alpha, work, chain=False):
    """Exact centroid of the aggregate mu(x) = max_k min(alpha_k, set_k(x)) of clipped
    triangles. mu is piecewise linear; its breakpoints are the sets' vertices, the points where
    a side meets its clip level, and the crossings of pieces of different sets. Between
    consecutive breakpoints mu is linear, so area and moment are integrated in closed form
    (area w (y1 + y2) / 2, moment w (x1 (2 y1 + y2) + x2 (y1 + 2 y2)) / 6). scikit-fuzzy samples
    the same function on its universe plus the clip points, so it differs only where two sets
    cross between its samples (tests: within 1e-4 of the output range). ``work``: scratch of
    :func:`centroid_work_size` floats (no allocation per call); ``chain``: the sets form a
    chain, integrate it by :func:`_chain_centroid`."""
    if chain:
        return _chain_centroid(sys, sets, n_sets, alpha, 0)
    # pieces y = s x + q on [xa, xb] of every active clipped set (rise, flat top, fall)
    K = 3 * n_sets
    ps = work[0:K]
    pq = work[K:2 * K]
    pa = work[2 * K:3 * K]
    pb = work[3 * K:4 * K]
    owner = work[4 * K:5 * K]
    pts = work[5 * K:]
    npc = 0
    m = 0
    for k in range(n_sets):
        al = alpha[k]
        if al <= 0.0:
            continue
        b = sets + 3 * k
        lo, top, hi = sys[b], sys[b + 1], sys[b + 2]
        r1 = lo + al * (top - lo)
        f1 = hi - al * (hi - top)
        if top > lo:
            s = 1.0 / (top - lo)
            ps[npc], pq[npc], pa[npc], pb[npc], owner[npc] = s, -s * lo, lo, r1, k
            npc += 1
        ps[npc], pq[npc], pa[npc], pb[npc], owner[npc] = 0.0, al, r1, f1, k
        npc += 1
        if hi > top:
            s = -1.0 / (hi - top)
            ps[npc], pq[npc], pa[npc], pb[npc], owner[npc] = s, -s * hi, f1, hi, k
            npc += 1
        pts[m] = lo
        pts[m + 1] = r1
        pts[m + 2] = f1
        pts[m + 3] = hi
        m += 4
    if npc == 0:
        return 0.0
    for u in range(npc):
        for v in range(u + 1, npc):
            if owner[u] == owner[v] or ps[u] == ps[v]:
                continue
            x = (pq[v] - pq[u]) / (ps[u] - ps[v])
            if pa[u] < x < pb[u] and pa[v] < x < pb[v]:
                pts[m] = x
                m += 1
    _sort_head(pts, m)
    sum_ma = 0.0
    sum_a = 0.0
    x1 = pts[0]
    y1 = 0.0
    for i in range(m):
        x2 = pts[i]
        y2 = 0.0
        for k in range(n_sets):
            al = alpha[k]
            if al > 0.0:
                b = sets + 3 * k
                mu = tri(x2, sys[b], sys[b + 1], sys[b + 2])
                if mu > al:
                    mu = al
                if mu > y2:
                    y2 = mu
        w = x2 - x1
        if w > 0.0:
            sum_a += 0.5 * w * (y1 + y2)
            sum_ma += w * (x1 * (2.0 * y1 + y2) + x2 * (y1 + 2.0 * y2)) / 6.0
        x1 = x2
        y1 = y2
    return sum_ma / max(sum_a, 2.220446049250313e-16)


@njit(cache=True, inline="always")
def _clip_to_universe(sys, n, x):
    lo, hi = sys[1], sys[n]
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True)
def _memberships(sys, n, sets, n_sets, x, mu):
    """Memberships of the crisp input x (clipped to the universe) in the n_sets triangles that
    start at sys[sets], into mu[:n_sets]."""
    x = _clip_to_universe(sys, n, x)
    for k in range(n_sets):
        b = sets + 3 * k
        mu[k] = tri(x, sys[b], sys[b + 1], sys[b + 2])


@njit(cache=True, inline="always")
def _chain_pair(sys, n, sets, n_sets, x):
    """For input sets that form a chain: x (clipped to the universe) lies between the peaks of
    sets k and k + 1, its memberships mu_k, mu_k+1 (by :func:`tri`, as :func:`_memberships`),
    every other set's 0. Returns (k, mu_k, mu_k+1); k = -1 outside the outer peaks (no set)."""
    x = _clip_to_universe(sys, n, x)
    if x < sys[sets + 1] or x > sys[sets + 3 * (n_sets - 1) + 1]:
        return -1, 0.0, 0.0
    k = 0
    while k < n_sets - 2 and x > sys[sets + 3 * (k + 1) + 1]:
        k += 1
    b = sets + 3 * k
    return (k, tri(x, sys[b], sys[b + 1], sys[b + 2]),
            tri(x, sys[b + 3], sys[b + 4], sys[b + 5]))


# each system's flat array ends with its own scratch (memberships, clip levels, the centroid's
# pieces and breakpoints), so an evaluation allocates nothing; a loop evaluates on its own copy
TF_SCRATCH = 9 + 5 + centroid_work_size(5)
PID_SCRATCH = 14 + 21 + centroid_work_size(7)


@njit(cache=True)
def tf_fuzzy(sys, e, r, a):
    """The TF-ADRC module: inputs (clipped to the universe) with 3 sets each, 27 rules, output o
    with 5 sets; returns the centroid. Input sets in a chain (ours): each input activates two
    neighbouring sets at most, so 8 of the 27 rules are visited; the clip levels are the same
    min / max of the same memberships either way."""
    n = int(sys[0])
    ins = 1 + n
    outs = ins + 9
    rules = outs + 15
    chain = sys[rules + 27] != 0.0
    w0 = rules + 29
    al = w0 + 9                        # the five clip levels sys[al:al + 5]
    for o in range(5):
        sys[al + o] = 0.0
    if sys[rules + 28] != 0.0:
        ke, e0, e1 = _chain_pair(sys, n, ins, 3, e)
        kr, r0, r1 = _chain_pair(sys, n, ins, 3, r)
        ka, a0, a1 = _chain_pair(sys, n, ins, 3, a)
        if ke >= 0 and kr >= 0 and ka >= 0:
            for i in range(2):
                mi = e0 if i == 0 else e1
                if mi <= 0.0:
                    continue
                for j in range(2):
                    mj = min(mi, r0 if j == 0 else r1)
                    if mj <= 0.0:
                        continue
                    for k in range(2):
                        w = min(mj, a0 if k == 0 else a1)
                        o = al + int(sys[rules + 9 * (ke + i) + 3 * (kr + j) + ka + k])
                        if w > sys[o]:
                            sys[o] = w
    else:
        me = sys[w0:w0 + 3]
        mr = sys[w0 + 3:w0 + 6]
        ma = sys[w0 + 6:w0 + 9]
        _memberships(sys, n, ins, 3, e, me)
        _memberships(sys, n, ins, 3, r, mr)
        _memberships(sys, n, ins, 3, a, ma)
        for i in range(3):
            for j in range(3):
                for k in range(3):
                    w = min(me[i], mr[j], ma[k])
                    o = al + int(sys[rules + 9 * i + 3 * j + k])
                    if w > sys[o]:
                        sys[o] = w
    if chain:
        return _chain_centroid(sys, outs, 5, sys, al)
    return mamdani_centroid(sys, n, outs, 5, sys[al:al + 5], sys[w0 + 14:], False)


@njit(cache=True)
def pid_fuzzy(sys, e, ec, out, at=0):
    """The fuzzy PID's tables: inputs e, ec (clipped) with 7 sets, 49 rules, three outputs
    (dKp, dKi, dKd) on the same 7 sets; writes the three centroids to out[at:at + 3]. Input
    sets in a chain (ours): 4 of the 49 rules are visited."""
    n = int(sys[0])
    sets = 1 + n
    rules = sets + 21
    chain = sys[rules + 147] != 0.0
    w0 = rules + 149
    al = w0 + 14                       # the clip levels of output q: sys[al + 7 q:al + 7 q + 7]
    for o in range(21):
        sys[al + o] = 0.0
    if sys[rules + 148] != 0.0:
        ke, e0, e1 = _chain_pair(sys, n, sets, 7, e)
        kc, c0, c1 = _chain_pair(sys, n, sets, 7, ec)
        if ke >= 0 and kc >= 0:
            for i in range(2):
                mi = e0 if i == 0 else e1
                if mi <= 0.0:
                    continue
                for j in range(2):
                    w = min(mi, c0 if j == 0 else c1)
                    if w <= 0.0:
                        continue
                    row = rules + 3 * (7 * (ke + i) + kc + j)
                    for q in range(3):
                        o = al + 7 * q + int(sys[row + q])
                        if w > sys[o]:
                            sys[o] = w
    else:
        me = sys[w0:w0 + 7]
        mc = sys[w0 + 7:w0 + 14]
        _memberships(sys, n, sets, 7, e, me)
        _memberships(sys, n, sets, 7, ec, mc)
        for i in range(7):
            if me[i] == 0.0:
                continue
            for j in range(7):
                w = min(me[i], mc[j])
                if w == 0.0:
                    continue
                row = rules + 3 * (7 * i + j)
                for q in range(3):
                    o = al + 7 * q + int(sys[row + q])
                    if w > sys[o]:
                        sys[o] = w
    for q in range(3):
        if chain:
            out[at + q] = _chain_centroid(sys, sets, 7, sys, al + 7 * q)
        else:
            out[at + q] = mamdani_centroid(sys, n, sets, 7, sys[al + 7 * q:al + 7 * q + 7],
                                           sys[w0 + 35:], False)
