"""The rod-position transducer and the loop's delay: what a controller measures.

A real servo card reads a magnetostrictive (or similar) transducer: a few µm of resolution, a
few µm of noise, maybe an offset, and its command reaches the valve one or more control
periods after the sample. Per cylinder and control tick k (``[sensing]``, all 0 = exact):

    y_meas(k) = Q(y(k - d) + bias + n(k - d)),   Q(x) = res * round(x / res)

with white noise n ~ N(0, noise_rms²) drawn from the run's seed through a stream of its own
(the load histories do not change when the noise is switched on), and d = ``delay_periods``
(the first d ticks see the first sample). Every controller, built-in or plug-in, sees y_meas;
its ESO and tracking differentiators filter it, as on a real controller. The true rod position
is what the recordings and metrics use; the measurement is recorded beside it (``meas_m``).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

__all__ = ["Sensing", "make_sensing", "measure", "SENSING_STREAM", "no_sensing"]

#: the noise stream's key, mixed with the run's seed
SENSING_STREAM = 0x53454E53

#: ``on``: any imperfection at all; ``noise`` (ticks, cylinders) [m]; ``bias_m``,
#: ``resolution_m``; ``delay`` in ticks; ``buf``: the delay line (delay + 1, cylinders)
Sensing = namedtuple("Sensing", "on noise bias_m resolution_m delay buf")


def no_sensing(n_cylinders: int) -> Sensing:
    """The exact transducer (the clean defaults)."""
    return Sensing(False, np.zeros((1, n_cylinders)), 0.0, 0.0, 0,
                   np.zeros((1, n_cylinders)))


def make_sensing(params, n_ticks: int, n_cylinders: int, seed: int) -> Sensing:
    """The transducer of ``params.sensing`` for a run of ``n_ticks`` with ``seed``."""
    s = params.sensing
    on = bool(s.resolution_um or s.noise_rms_um or s.bias_um or s.delay_periods)
    if not on:
        return no_sensing(n_cylinders)
    rng = np.random.default_rng([int(seed), SENSING_STREAM])
    noise = (rng.normal(0.0, s.noise_rms_um * 1e-6, (n_ticks, n_cylinders))
             if s.noise_rms_um > 0 else np.zeros((n_ticks, n_cylinders)))
    d = int(s.delay_periods)
    return Sensing(True, noise, s.bias_um * 1e-6, s.resolution_um * 1e-6, d,
                   np.zeros((d + 1, n_cylinders)))


@njit(cache=True)
def measure(sens, k, c, y):
    """The measurement of cylinder c at tick k of the true rod position y [m]."""
    if not sens.on:
        return y
    ym = y + sens.bias_m + sens.noise[k, c]
    res = sens.resolution_m
    if res > 0.0:
        ym = math.floor(ym / res + 0.5) * res
    d = sens.delay
    if d > 0:
        n = d + 1
        sens.buf[k % n, c] = ym
        ym = sens.buf[(k - d) % n, c] if k >= d else sens.buf[0, c]
    return ym
