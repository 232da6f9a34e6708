"""The compiled core: hydraulics, controllers, fuzzy inference and the closed loop, in numba.

This is the one implementation of the per-step arithmetic; :mod:`.hydraulics`,
:mod:`.controllers` and :mod:`.fuzzy` wrap it in readable classes (their docstrings state the
equations), and :mod:`.simulation` runs whole stretches of the loop here, calling MuJoCo's
``mj_step1``/``mj_step2`` from compiled code, so a closed-loop step costs little more than a bare
``mj_step``. Numba because profiling showed the pure-Python hydraulics and controllers took
7-10x the MuJoCo step itself (see ``make bench``).

State lives in float64 arrays with the index layouts below, one row per cylinder (or per
simulation x cylinder in batches), so the Python wrappers, the serial loop and the batched loop
all work on the same memory.
"""

from __future__ import annotations

import ctypes
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

# ---------------------------------------------------------------- hydraulic layouts
# parameters (per cylinder)
# H_CTP: leakage coefficient; the leak is H_CTP (P1 - H_LR P2), H_LR = 1 for the physical
# piston leak, R = A2/A1 for the paper's load-pressure form. H_IU: valve underlap in mA.
H_A1, H_A2, H_BETA, H_PS, H_PT, H_RELIEF, H_CTP, H_V01, H_V02, H_KA, H_IMAX, H_TAU, H_DPCR2, \
    H_KFLOW, H_STROKE, H_FRIC, H_FS, H_FC, H_VS, H_LR, H_IU = range(21)
N_HP = 21
# state (S_MAKEUP: volume the anti-cavitation check valves fed from the return line)
# S_ECLAMP: oil energy the relief (-) and anti-cavitation (+) valves change by clamping pressures
S_P1, S_P2, S_I, S_Q1, S_Q2, S_QL, S_F, S_RELIEF, S_ESUP, S_ETHR, S_ELEAK, S_EROD, S_EBND, \
    S_MAKEUP, S_ECLAMP = range(15)
N_HS = 15

# ---------------------------------------------------------------- controller layouts
PID, FUZZY_PID, ADRC, TF_ADRC = 0, 1, 2, 3
# a controller written in Python (the plug-in protocol): the loop calls it between compiled
# ticks and leaves its command in the state slot X_U, which the kernel then applies
EXTERNAL = 4
BUILTIN_KINDS = (PID, FUZZY_PID, ADRC, TF_ADRC)
X_U = 0
# parameters: common, then PID family or ADRC family
C_KF, C_UMAX = 0, 1
C_KP, C_KI, C_KD, C_TF, C_DKP, C_DKI, C_DKD, C_ES, C_ERS = range(2, 11)
# C_FMODE: TF-ADRC fuzzy compensation, SCHEDULE or PAPER_RELAY; C_SG: schedule gain;
# C_OSPAN: o_max - o_rest of the surface (normalises o)
C_R0, C_H0, C_R02, C_B1, C_B2, C_B3, C_B4, C_B0, C_L1, C_L2, C_L3, C_FILT, C_RAMP, C_GE, C_GR, \
    C_GA, C_KU, C_BL, C_OREST, C_FMODE, C_SG, C_OSPAN = range(2, 24)
N_CP = 24
SCHEDULE, PAPER_RELAY = 0, 1
# state, PID family (P_YF: filtered measurement, for the derivative on the measurement)
P_STARTED, P_EF, P_P, P_I, P_D, P_U, P_DKP, P_DKI, P_DKD, P_YF = range(10)
# state, ADRC family
A_V1, A_V2, A_W1, A_W2, A_Z1, A_Z2, A_Z3, A_Z4, A_U, A_U0, A_DU, A_E1, A_E2, A_E3, A_T, A_O = \
    range(16)
N_CS = 16

# recorded quantities, in simulation.QUANTITIES order
R_REF, R_POS, R_VEL, R_REFVEL, R_U, R_P1, R_P2, R_F, R_LOAD = range(9)
N_REC = 9

# loop status codes
OK, BAD_PRESSURE, BAD_STATE, BAD_WARNING = 0, 1, 2, 3


# ---------------------------------------------------------------- MuJoCo from compiled code
@lru_cache(maxsize=1)
def mujoco_step_addresses() -> tuple[int, int]:
    """Addresses of mj_step1 and mj_step2 in the libmujoco the Python bindings use (the wheel
    ships it beside them; dlopen returns the already loaded library), passed to the loop kernels
    as integers so that the kernels stay cacheable (no ctypes objects baked into them). Looked
    up once per process, not per loop."""
    import mujoco
    here = Path(mujoco.__file__).parent
    names = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib")) + \
        sorted(here.glob("mujoco*.dll"))
    if not names:
        raise ImportError(f"libmujoco not found beside the mujoco package in {here}")
    lib = ctypes.CDLL(str(names[0]))
    return (ctypes.cast(lib.mj_step1, ctypes.c_void_p).value,
            ctypes.cast(lib.mj_step2, ctypes.c_void_p).value)


@intrinsic
def _call_mj(typingctx, fn, m, d):
    """Call the C function void fn(const mjModel*, mjData*) at address ``fn``."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        from llvmlite import ir
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()
    return sig, codegen


# ---------------------------------------------------------------- hydraulics
@njit(cache=True)
def hydraulic_substeps(hp, dt):
    """Sub-steps keeping the explicit pressure update at <= 0.3 of its stability limit: the
    fastest pressure mode is be/Vmin (2 Ctp + valve slope at dp = 0)."""
    v_min = min(hp[H_V01], hp[H_V02])
    slope = hp[H_KFLOW] * (hp[H_IMAX] + hp[H_IU]) / hp[H_DPCR2] ** 0.25
    rate = hp[H_BETA] / v_min * (2.0 * hp[H_CTP] + slope)
    return max(1, int(math.ceil(dt * rate / 0.6)))


@njit(cache=True)
def cylinder_step(hp, hs, u_V, y_m, ydot_m_s, dt, n):
    """Advance one cylinder's valve and chamber pressures by dt (n explicit sub-steps) with the
    rod at y moving at ẏ; returns the rod force P1 A1 - P2 A2 [N] (NaN pressures are left for
    the caller's range check). Equations: :mod:`rnmujoco.hydraulics`."""
    # signal chain: controller volts -> amplifier mA -> saturated solenoid current -> spool lag
    i_max = hp[H_IMAX]
    i_cmd = hp[H_KA] * u_V
    if i_cmd > i_max:
        i_cmd = i_max
    elif i_cmd < -i_max:
        i_cmd = -i_max
    tau = hp[H_TAU]
    if tau > 0.0:
        hs[S_I] += (i_cmd - hs[S_I]) * (1.0 - math.exp(-dt / tau))
    else:
        hs[S_I] = i_cmd
    i = hs[S_I]

    a1, a2, stroke = hp[H_A1], hp[H_A2], hp[H_STROKE]
    y = min(max(y_m, 0.0), stroke)  # volumes at the stop, however deep the contact
    v1 = hp[H_V01] + a1 * y
    v2 = hp[H_V02] + a2 * (stroke - y)
    beta = hp[H_BETA]
    c1 = beta / v1
    c2 = beta / v2
    a1v = a1 * ydot_m_s
    a2v = a2 * ydot_m_s
    h = dt / n
    p1, p2 = hs[S_P1], hs[S_P2]
    ps, pt, kf, cr2, ctp = hp[H_PS], hp[H_PT], hp[H_KFLOW], hp[H_DPCR2], hp[H_CTP]
    lr = hp[H_LR]
    # land openings (in mA of spool travel) of the underlapped 4/3 valve: P->A and B->T open
    # with +i, A->T and P->B with -i; each passes the underlap iu at null
    iu = hp[H_IU]
    o_pa = max(iu + i, 0.0)
    o_at = max(iu - i, 0.0)
    p_relief = hp[H_RELIEF]
    relief = makeup = 0.0
    e_sup = e_thr = e_leak = e_rod = e_bnd = e_clamp = 0.0
    half_beta = 0.5 / beta
    q1 = q2 = ql = 0.0
    for _ in range(n):
        d_pa, d_at, d_pb, d_bt = ps - p1, p1 - pt, ps - p2, p2 - pt
        q_pa = kf * o_pa * d_pa / (d_pa * d_pa + cr2) ** 0.25
        q_at = kf * o_at * d_at / (d_at * d_at + cr2) ** 0.25
        q_pb = kf * o_at * d_pb / (d_pb * d_pb + cr2) ** 0.25
        q_bt = kf * o_pa * d_bt / (d_bt * d_bt + cr2) ** 0.25
        q1 = q_pa - q_at          # net valve flow into the cap side
        q2 = q_bt - q_pb          # net valve flow out of the rod side
        ql = ctp * (p1 - lr * p2)
        # energy bookkeeping over this sub-step (pressures at its start): supply in, tank out,
        # the four lands' throttling (dp q >= 0 on each), leakage, rod work, moving boundary
        e_sup += (ps * (q_pa + q_pb) - pt * (q_at + q_bt)) * h
        e_thr += (d_pa * q_pa + d_at * q_at + d_pb * q_pb + d_bt * q_bt) * h
        e_leak += ql * (p1 - p2) * h
        e_rod += (p1 * a1v - p2 * a2v) * h
        e_bnd += (a1v * p1 * p1 - a2v * p2 * p2) * half_beta * h
        p1 += h * c1 * (q1 - a1v - ql)
        p2 += h * c2 * (-q2 + a2v + ql)
        if p1 > p_relief:
            relief += (p1 - p_relief) / c1
            e_clamp += (p_relief * p_relief - p1 * p1) * 0.5 / c1
            p1 = p_relief
        elif p1 < pt:
            makeup += (pt - p1) / c1
            e_clamp += (pt * pt - p1 * p1) * 0.5 / c1
            p1 = pt
        if p2 > p_relief:
            relief += (p2 - p_relief) / c2
            e_clamp += (p_relief * p_relief - p2 * p2) * 0.5 / c2
            p2 = p_relief
        elif p2 < pt:
            makeup += (pt - p2) / c2
            e_clamp += (pt * pt - p2 * p2) * 0.5 / c2
            p2 = pt
    hs[S_P1], hs[S_P2] = p1, p2
    hs[S_Q1], hs[S_Q2], hs[S_QL] = q1, q2, ql
    hs[S_RELIEF] += relief
    hs[S_MAKEUP] += makeup
    hs[S_ECLAMP] += e_clamp
    hs[S_ESUP] += e_sup
    hs[S_ETHR] += e_thr
    hs[S_ELEAK] += e_leak
    hs[S_EROD] += e_rod
    hs[S_EBND] += e_bnd
    f = p1 * a1 - p2 * a2
    hs[S_F] = f
    return f


@njit(cache=True)
def stribeck_extra_force(hp, v):
    """The part of the Stribeck friction MuJoCo's dry-friction constraint (break-away, exact
    stiction) does not give: (Fs - Fc)(1 - exp(-(v/vs)^2)) along the motion (tanh: smooth sign).
    See :func:`rnmujoco.plant.stribeck_extra_force`."""
    x = v / hp[H_VS]
    return (hp[H_FS] - hp[H_FC]) * (1.0 - math.exp(-x * x)) * math.tanh(v / 1e-4)


# ---------------------------------------------------------------- fuzzy inference
# A Mamdani system is one flat float64 array (built by rnmujoco.fuzzy): the number n of universe
# samples, the n samples, the triangles (a, b, c) of the input sets, of the output sets, then the
# rule table (output set index per combination of input sets, row-major). Evaluation is exact,
# the same arithmetic as scikit-fuzzy: triangle memberships, AND = min, implication = min,
# aggregation = max, and the centroid of the sampled aggregate (skfuzzy.defuzzify.centroid).
@njit(cache=True)
def tri(x, a, b, c):
    """Triangular membership (a = b or b = c make a shoulder), as skfuzzy.trimf."""
    if x < a or x > c:
        return 0.0
    if x == b:
        return 1.0
    if x < b:
        return (x - a) / (b - a)
    return (c - x) / (c - b)


@njit(cache=True)
def mamdani_centroid(sys, n, sets, n_sets, alpha):
    """Exact centroid of the aggregate mu(x) = max_k min(alpha_k, set_k(x)) of clipped
    triangles. mu is piecewise linear; its breakpoints are the sets' vertices, the points where
    a side meets its clip level, and the crossings of pieces of different sets. Between
    consecutive breakpoints mu is linear, so area and moment are integrated in closed form
    (area w (y1 + y2) / 2, moment w (x1 (2 y1 + y2) + x2 (y1 + 2 y2)) / 6). scikit-fuzzy samples
    the same function on its universe plus the clip points, so it differs only where two sets
    cross between its samples (tests: within 1e-4 of the output range)."""
    # pieces y = s x + q on [xa, xb] of every active clipped set (rise, flat top, fall)
    ps = np.empty(3 * n_sets)
    pq = np.empty(3 * n_sets)
    pa = np.empty(3 * n_sets)
    pb = np.empty(3 * n_sets)
    owner = np.empty(3 * n_sets, np.int64)
    pts = np.empty(64 + 3 * n_sets * 3 * n_sets)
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
    for i in range(1, m):            # insertion sort (a few dozen points)
        val = pts[i]
        j = i - 1
        while j >= 0 and pts[j] > val:
            pts[j + 1] = pts[j]
            j -= 1
        pts[j + 1] = val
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


@njit(cache=True)
def _clip_to_universe(sys, n, x):
    lo, hi = sys[1], sys[n]
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True)
def _memberships(sys, n, sets, n_sets, x):
    """Memberships of the crisp input x (clipped to the universe) in the n_sets triangles that
    start at sys[sets]."""
    x = _clip_to_universe(sys, n, x)
    mu = np.empty(n_sets)
    for k in range(n_sets):
        b = sets + 3 * k
        mu[k] = tri(x, sys[b], sys[b + 1], sys[b + 2])
    return mu


@njit(cache=True)
def tf_fuzzy(sys, e, r, a):
    """The TF-ADRC module: inputs (clipped to the universe) with 3 sets each, 27 rules, output o
    with 5 sets; returns the centroid."""
    n = int(sys[0])
    ins = 1 + n
    outs = ins + 9
    rules = outs + 15
    me = _memberships(sys, n, ins, 3, e)
    mr = _memberships(sys, n, ins, 3, r)
    ma = _memberships(sys, n, ins, 3, a)
    alpha = np.zeros(5)
    for i in range(3):
        for j in range(3):
            for k in range(3):
                w = min(me[i], mr[j], ma[k])
                o = int(sys[rules + 9 * i + 3 * j + k])
                if w > alpha[o]:
                    alpha[o] = w
    return mamdani_centroid(sys, n, outs, 5, alpha)


@njit(cache=True)
def pid_fuzzy(sys, e, ec, out):
    """The fuzzy PID's tables: inputs e, ec (clipped) with 7 sets, 49 rules, three outputs
    (dKp, dKi, dKd) on the same 7 sets; writes the three centroids to out[:3]."""
    n = int(sys[0])
    sets = 1 + n
    rules = sets + 21
    me = _memberships(sys, n, sets, 7, e)
    mc = _memberships(sys, n, sets, 7, ec)
    alpha = np.zeros((3, 7))
    for i in range(7):
        if me[i] == 0.0:
            continue
        for j in range(7):
            w = min(me[i], mc[j])
            if w == 0.0:
                continue
            row = rules + 3 * (7 * i + j)
            for q in range(3):
                o = int(sys[row + q])
                if w > alpha[q, o]:
                    alpha[q, o] = w
    for q in range(3):
        out[q] = mamdani_centroid(sys, n, sets, 7, alpha[q])


# ---------------------------------------------------------------- controllers
@njit(cache=True)
def saturate(u, limit):
    return limit if u > limit else (-limit if u < -limit else u)


@njit(cache=True)
def fhan(x1, x2, r, h):
    """Han's fastest-control synthesis function (see :mod:`rnmujoco.controllers.adrc`)."""
    d = r * h
    d0 = h * d
    y = x1 + h * x2
    a0 = math.sqrt(d * d + 8.0 * r * abs(y))
    if abs(y) > d0:
        a = x2 + 0.5 * (a0 - d) * (1.0 if y > 0 else -1.0)
    else:
        a = x2 + y / h
    if abs(a) > d:
        return -r * (1.0 if a > 0 else -1.0)
    return -r * a / d


@njit(cache=True)
def td_step(s, i, r0, h0, v0, h):
    """Tracking differentiator with state (s[i], s[i+1]) = (v1, v2) driven by v0."""
    fh = fhan(s[i] - v0, s[i + 1], r0, h0)
    s[i] += h * s[i + 1]
    s[i + 1] += h * fh


@njit(cache=True)
def eso_step(z, i, b1, b2, b3, b4, b0, y, u, h):
    """Fourth-order linear ESO (Euler form) with state z[i:i+4]."""
    e = z[i] - y
    z1, z2, z3, z4 = z[i], z[i + 1], z[i + 2], z[i + 3]
    z[i] = z1 + h * (z2 - b1 * e)
    z[i + 1] = z2 + h * (z3 - b2 * e)
    z[i + 2] = z3 + h * (z4 - b3 * e + b0 * u)
    z[i + 3] = z4 - h * b4 * e


@njit(cache=True)
def pid_step(kind, cp, cs, g2, g2n, ref_m, y_m, dt):
    """PID / fuzzy PID (equations: :mod:`rnmujoco.controllers.pid`, ``.fuzzy_pid``)."""
    kf = cp[C_KF]
    e = kf * (ref_m - y_m)
    y = kf * y_m
    if cs[P_STARTED] == 0.0:
        cs[P_EF] = e
        cs[P_YF] = y
        cs[P_STARTED] = 1.0
    alpha = 1.0 - math.exp(-dt / cp[C_TF])
    e_prev = cs[P_EF]
    cs[P_EF] += alpha * (e - cs[P_EF])
    de = (cs[P_EF] - e_prev) / dt          # error rate: the fuzzy tables' input ec
    y_prev = cs[P_YF]
    cs[P_YF] += alpha * (y - cs[P_YF])
    dmeas = -(cs[P_YF] - y_prev) / dt      # derivative on the measurement: no kick on steps
    kp, ki, kd = cp[C_KP], cp[C_KI], cp[C_KD]
    if kind == FUZZY_PID:
        pid_fuzzy(g2, e * cp[C_ES], de * cp[C_ERS], cs[P_DKP:P_DKP + 3])
        kp = max(0.0, kp + cp[C_DKP] * cs[P_DKP])
        ki = max(0.0, ki + cp[C_DKI] * cs[P_DKI])
        kd = max(0.0, kd + cp[C_DKD] * cs[P_DKD])
    umax = cp[C_UMAX]
    cs[P_P] = kp * e
    cs[P_D] = kd * dmeas
    # the integrator holds the I term (Ki e dt summed), so gain changes don't make it jump;
    # anti-windup: no integration while saturated in the error's direction, |I| <= limit
    u_unsat = cs[P_P] + cs[P_I] + cs[P_D]
    if not (abs(u_unsat) >= umax and e * u_unsat > 0):
        cs[P_I] = saturate(cs[P_I] + ki * e * dt, umax)
    cs[P_U] = saturate(cs[P_P] + cs[P_I] + cs[P_D], umax)
    return cs[P_U]


@njit(cache=True)
def adrc_step(kind, cp, cs, g3, g3n, ref_m, y_m, dt):
    """ADRC / TF-ADRC (equations: :mod:`rnmujoco.controllers.adrc`, ``.tf_adrc``)."""
    kf = cp[C_KF]
    y = kf * y_m
    td_step(cs, A_V1, cp[C_R0], cp[C_H0], kf * ref_m, dt)
    td_step(cs, A_W1, cp[C_R02], cp[C_H0], cs[A_V2], dt)
    b0 = cp[C_B0]
    eso_step(cs, A_Z1, cp[C_B1], cp[C_B2], cp[C_B3], cp[C_B4], b0, y, cs[A_U], dt)
    e1 = cs[A_E1] = cs[A_V1] - cs[A_Z1]
    e2 = cs[A_E2] = cs[A_V2] - cs[A_Z2]
    e3 = cs[A_E3] = cs[A_W2] - cs[A_Z3]
    cs[A_U0] = cp[C_L1] * e1 + cp[C_L2] * e2 + cp[C_L3] * e3
    du = 0.0
    if kind == TF_ADRC:
        o = tf_fuzzy(g3, abs(e1) * cp[C_GE], abs(e2) * cp[C_GR], abs(e3) * cp[C_GA])
        cs[A_O] = o
        if cp[C_FMODE] == SCHEDULE:
            # o schedules the position gain: lambda1 (1 + k o_n), o_n in [0, 1]
            o_n = max(0.0, (o - cp[C_OREST]) / cp[C_OSPAN])
            du = cp[C_SG] * o_n * cp[C_L1] * e1
        else:
            bl = cp[C_BL]
            if bl > 0:
                s = e1 / bl
                s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
            else:
                s = float((e1 > 0) - (e1 < 0))
            du = cp[C_KU] * (o - cp[C_OREST]) * s
    cs[A_DU] = du
    umax = cp[C_UMAX]
    u = saturate(cs[A_U0] - cs[A_Z4] / b0 + du, umax)
    u_prev = cs[A_U]
    if cp[C_FILT] > 0.0:      # low-pass on the output (paper: "add a filter")
        u = u_prev + (u - u_prev) * (1.0 - math.exp(-dt / cp[C_FILT]))
    cs[A_T] += dt
    ramp = cp[C_RAMP]
    if cs[A_T] < ramp:        # limiter in the initial stage, ramping out smoothly
        u = saturate(u, umax * cs[A_T] / ramp)
    cs[A_U] = u
    return u


@njit(cache=True)
def controller_step(kind, cp, cs, g3, g3n, g2, g2n, ref_m, y_m, dt):
    if kind == EXTERNAL:
        return cs[X_U]
    if kind <= FUZZY_PID:
        return pid_step(kind, cp, cs, g2, g2n, ref_m, y_m, dt)
    return adrc_step(kind, cp, cs, g3, g3n, ref_m, y_m, dt)


# ---------------------------------------------------------------- the closed loop
@njit(cache=True)
def arm_gravity_loads(qfrc_bias, act_moment, rownnz, rowadr, colind, act, out):
    """Rod forces that would balance gravity and velocity-dependent forces now: solve
    moment[:, :2]^T F = qfrc_bias[:2] for the two cylinders' actuators ``act``."""
    m = np.zeros((2, 2))
    for r in range(2):
        a = act[r]
        for j in range(rownnz[a]):
            c = colind[rowadr[a] + j]
            if c < 2:
                m[r, c] = act_moment[rowadr[a] + j]
    a_, b_, c_, d_ = m[0, 0], m[0, 1], m[1, 0], m[1, 1]
    t1, t2 = qfrc_bias[0], qfrc_bias[1]
    det = a_ * d_ - b_ * c_
    out[0] = (d_ * t1 - c_ * t2) / det
    out[1] = (a_ * t2 - b_ * t1) / det


@njit(cache=True)
def apply_forces(hp, hs, nsub, u, pos, vel, pidx, poff, act, load_act, fl, ctrl, dt):
    """One physics step's hydraulics: every cylinder's pressures from the latest rod motion,
    its force (plus Stribeck friction) into ctrl, the bench's external load FL too."""
    for c in range(hp.shape[0]):
        v = vel[pidx[c]]
        f = cylinder_step(hp[c], hs[c], u[c], pos[pidx[c]] - poff[c], v, dt, nsub[c])
        if hp[c, H_FRIC] != 0.0:
            f += stribeck_extra_force(hp[c], v)
        ctrl[act[c]] = f
        if load_act[c] >= 0:
            ctrl[load_act[c]] = -fl[c]


@njit(cache=True)
def check_state(hp, hs, qpos, qvel, warn, bad_warn, status):
    """Status of the plant: OK, or the first problem found (code, cylinder or warning, which
    pressure) written to status[0], status[2], status[3]."""
    for w in bad_warn:
        if warn[w] > 0:
            status[0], status[2], status[3] = BAD_WARNING, w, 0
            return BAD_WARNING
    s = 0.0
    for x in qpos:
        s += x
    for x in qvel:
        s += x
    if not math.isfinite(s):
        status[0], status[2], status[3] = BAD_STATE, -1, 0
        return BAD_STATE
    for c in range(hp.shape[0]):
        lo, hi = hp[c, H_PT] - 1.0, hp[c, H_RELIEF] + 1.0
        for q in range(2):
            p = hs[c, S_P1 + q]
            if not (lo <= p <= hi):
                status[0], status[2], status[3] = BAD_PRESSURE, c, q
                return BAD_PRESSURE
    return OK


@njit(cache=True)
def control_tick(k, kinds, cp, cs, g3, g3n, g2, g2n, ref, ref_vel, loads, has_load,
                 pos, vel, pidx, poff, hs, u, fl, arm, qfrc_bias, act_moment, rownnz, rowadr,
                 colind, act, rec, terms, record_terms, tc, head_force, has_head, xfrc, head_i):
    """Tick k: measure each rod, run its controller, record; u and fl hold for the tick, and so
    does the external clamp-head force (world z component ``xfrc[head_i]``, positive down)."""
    if has_head:
        xfrc[head_i] = -head_force[k]
    if arm:
        arm_gravity_loads(qfrc_bias, act_moment, rownnz, rowadr, colind, act, fl)
    for c in range(kinds.shape[0]):
        y = pos[pidx[c]] - poff[c]
        r = ref[k, c]
        u[c] = controller_step(kinds[c], cp[c], cs[c], g3, g3n, g2, g2n, r, y, tc)
        if has_load:
            fl[c] = loads[k, c]
        rec[k, c, R_REF] = r
        rec[k, c, R_POS] = y
        rec[k, c, R_VEL] = vel[pidx[c]]
        rec[k, c, R_REFVEL] = ref_vel[k, c]
        rec[k, c, R_U] = u[c]
        rec[k, c, R_P1] = hs[c, S_P1]
        rec[k, c, R_P2] = hs[c, S_P2]
        rec[k, c, R_F] = hs[c, S_F]
        rec[k, c, R_LOAD] = fl[c]
        if record_terms:
            for j in range(cs.shape[1]):
                terms[k, c, j] = cs[c, j]


@njit(cache=True)
def run_ticks(k0, k1, n_sub, dt, tc, fn1, fn2, m_addr, d_addr,
              kinds, cp, cs, g3, g3n, g2, g2n, ref, ref_vel, loads, has_load,
              pos, vel, pidx, poff, act, load_act, ctrl, hp, hs, nsub, u, fl,
              arm, qfrc_bias, act_moment, rownnz, rowadr, colind,
              qpos, qvel, warn, bad_warn, rec, terms, record_terms, status,
              head_force, has_head, xfrc, head_i, measured):
    """Ticks k0 <= k < k1 of one MjData: mj_step1 (positions, velocities, tendon lengths at
    the tick), control and record, then n_sub physics steps of [hydraulics, mj_step2,
    mj_step1 of the next]. ``measured``: the caller has already run the first tick's mj_step1
    (to give Python controllers the measurement). Stops after a tick whose state fails
    :func:`check_state`; returns the number of ticks completed (status[1] = the failing tick)."""
    for k in range(k0, k1):
        if not (measured and k == k0):
            _call_mj(fn1, m_addr, d_addr)
        control_tick(k, kinds, cp, cs, g3, g3n, g2, g2n, ref, ref_vel, loads, has_load,
                     pos, vel, pidx, poff, hs, u, fl, arm, qfrc_bias, act_moment, rownnz,
                     rowadr, colind, act, rec, terms, record_terms, tc, head_force, has_head,
                     xfrc, head_i)
        for s in range(n_sub):
            if s > 0:
                _call_mj(fn1, m_addr, d_addr)
            apply_forces(hp, hs, nsub, u, pos, vel, pidx, poff, act, load_act, fl, ctrl, dt)
            _call_mj(fn2, m_addr, d_addr)
        if check_state(hp, hs, qpos, qvel, warn, bad_warn, status) != OK:
            status[1] = k
            return k + 1
    return k1


@njit(cache=True)
def batch_control_tick(k, kinds, cp, cs, g3, g3n, g2, g2n, ref, ref_vel, loads, has_load,
                       pos, vel, pidx, poff, hs, u, fl, arm, qfrc_bias, act_moment, rownnz,
                       rowadr, colind, act, rec, terms, record_terms, tc, alive, head_force,
                       has_head, xfrc, head_i):
    """:func:`control_tick` for every live simulation b of a batch: state arrays have b first,
    the per-tick arrays (references, loads, records) have the tick first and b second, so that
    one tick of the whole batch reads and writes contiguous memory."""
    for b in range(kinds.shape[0]):
        if alive[b]:
            control_tick(k, kinds[b], cp[b], cs[b], g3, g3n, g2, g2n, ref[:, b], ref_vel[:, b],
                         loads[:, b], has_load, pos[b], vel[b], pidx, poff, hs[b], u[b], fl[b],
                         arm, qfrc_bias[b], act_moment[b], rownnz, rowadr, colind, act,
                         rec[:, b], terms[:, b], record_terms, tc, head_force[:, b], has_head,
                         xfrc[b], head_i)


@njit(cache=True)
def batch_apply_forces(hp, hs, nsub, u, pos, vel, pidx, poff, act, load_act, fl, ctrl, dt,
                       alive):
    for b in range(hp.shape[0]):
        if alive[b]:
            apply_forces(hp[b], hs[b], nsub[b], u[b], pos[b], vel[b], pidx, poff, act,
                         load_act, fl[b], ctrl[b], dt)


@njit(cache=True)
def batch_check(hp, hs, qpos, qvel, warn, bad_warn, status, alive, k):
    """Check every live simulation after tick k; a failing one is marked dead (status[b])."""
    for b in range(hp.shape[0]):
        if alive[b]:
            if check_state(hp[b], hs[b], qpos[b], qvel[b], warn[b], bad_warn, status[b]) != OK:
                status[b, 1] = k
                alive[b] = False
