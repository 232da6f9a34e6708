"""rnmujoco.simulation.borrowed: a bundle's arrays without reference counts, the same memory."""

from collections import namedtuple

import numpy as np
from numba import njit

from rnmujoco.physics.plant import OK, check_state
from rnmujoco.simulation.borrowed import borrow
from rnmujoco.simulation.core import _physics_step, control_tick
from rnmujoco.simulation.mjffi import call_mj

Bundle = namedtuple("Bundle", "a flag b n")


@njit
def _write_through(bundle):
    v = borrow(bundle)
    v.a[1, 2] = 7.0                  # a write through the borrowed view reaches the owner
    row = v.b[0]                     # a view of a borrowed array
    row[0] = -1.0
    return v.a.shape[0], v.a.shape[1], v.a.strides[0], v.flag, v.n, v.a[0, 0] + v.b[1, 1]


@njit
def _array(x):
    y = borrow(x)
    y[0] += 1.0
    return y.size


def test_a_borrowed_bundle_shares_its_arrays_and_keeps_its_scalars():
    a = np.arange(12.0).reshape(3, 4)
    b = np.ones((2, 2))[:, ::-1]     # strided
    rows, cols, stride, flag, n, s = _write_through(Bundle(a, True, b, 5))
    assert (rows, cols, stride, flag, n, s) == (3, 4, a.strides[0], True, 5, 1.0)
    assert a[1, 2] == 7.0 and b[0, 0] == -1.0
    x = np.zeros(4)
    assert _array(x) == 4 and x[0] == 1.0


@njit
def _counted_ticks(k0, k1, rates, mj, cyl, ctl, inp, out, sens):
    """run_ticks' loop skeleton without borrowing: every array reference counted."""
    for k in range(k0, k1):
        call_mj(mj.step1, mj.model, mj.data)
        control_tick(k, rates.tc_s, mj, cyl, ctl, inp, out, sens)
        for s in range(rates.n_sub):
            if s > 0:
                call_mj(mj.step1, mj.model, mj.data)
            _physics_step(rates, mj, cyl, inp)
            call_mj(mj.step2, mj.model, mj.data)
        if check_state(cyl.hp, cyl.hs, mj.qpos, mj.qvel, mj.warnings, mj.bad_warnings,
                       out.status) != OK:
            return k + 1
    return k1


def test_the_loop_is_bit_identical_with_borrowed_bundles():
    """run_ticks (borrowed bundles) records the same run as its loop skeleton with every
    array reference counted, bit for bit (TF-ADRC on the arc: both cylinders, fuzzy module)."""
    from rnmujoco.params import default_params
    from rnmujoco.simulation.core import run_ticks
    from rnmujoco.simulation.runner import make_loop
    from rnmujoco.simulation.scenarios import make_scenario
    params = default_params()
    sc = make_scenario("arc", None, params.simulation.control_period_s, 0, 500.0)
    borrowed = make_loop(sc, "tf-adrc", params)
    counted = make_loop(sc, "tf-adrc", params)
    n = 1500
    assert run_ticks(0, n, *borrowed.bundles(), borrowed.sensing, False) == n
    assert _counted_ticks(0, n, *counted.bundles(), counted.sensing) == n
    np.testing.assert_array_equal(borrowed.rec[:n], counted.rec[:n])
    assert np.isfinite(borrowed.rec[:n]).all() and np.abs(borrowed.rec[:n, :, 0]).max() > 0
