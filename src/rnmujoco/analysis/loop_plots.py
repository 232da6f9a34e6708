"""Bode and Nyquist plots of measured loop transfer functions (matplotlib, off-screen)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["bode_figure", "nyquist_figure"]


def _label(r) -> str:
    i = r.info
    tag = "" if r.status == "ok" else f" [{r.status}, {i.get('method')}]"
    return f"{i.get('pose', '')} {i.get('load_kg', 0):g} kg{tag}"


def bode_figure(controller: str, responses: dict):
    """Magnitude and phase of L(jw) per cylinder (columns), one curve per measurement;
    ``responses``: {cylinder: [LoopResponse, ...]}. The gain margin's and phase margin's
    frequencies are marked."""
    cyls = list(responses)
    fig, axes = plt.subplots(2, len(cyls), figsize=(6.5 * len(cyls), 7), sharex=True,
                             squeeze=False)
    for j, c in enumerate(cyls):
        mag_ax, ph_ax = axes[0, j], axes[1, j]
        for i, r in enumerate(responses[c]):
            if not np.isfinite(r.L).any():
                continue
            col = f"C{i % 10}"
            phase = np.degrees(np.unwrap(np.angle(r.L)))
            # the branch that starts between -360 and 0 degrees
            phase -= 360.0 * math.floor((phase[0] + 360.0) / 360.0)
            mag_ax.semilogx(r.freq_hz, 20 * np.log10(np.abs(r.L)), color=col, lw=1,
                            label=_label(r))
            ph_ax.semilogx(r.freq_hz, phase, color=col, lw=1)
            m = r.margins
            if math.isfinite(m.phase_crossover_hz):
                mag_ax.plot(m.phase_crossover_hz, -m.gm_db, "v", color=col, ms=6)
            if math.isfinite(m.crossover_hz):
                ph_ax.plot(m.crossover_hz, m.pm_deg - 180.0, "o", color=col, ms=5)
        mag_ax.axhline(0.0, color="k", lw=0.8)
        ph_ax.axhline(-180.0, color="k", lw=0.8)
        mag_ax.set_title(f"{controller}: loop {c}, L(jω) = −U_c/U")
        mag_ax.set_ylabel("|L| / dB")
        ph_ax.set_ylabel("∠L / deg")
        ph_ax.set_xlabel("frequency / Hz")
        for ax in (mag_ax, ph_ax):
            ax.grid(alpha=0.3, which="both")
        mag_ax.legend(fontsize=7, loc="lower left")
    # fixed margins: tight_layout measures every text first and costs a second per figure
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.95, wspace=0.22, hspace=0.08)
    return fig


def nyquist_figure(controller: str, responses: dict, radius: float = 3.0):
    """L(jw) in the complex plane per cylinder near -1 (within ``radius``), with the unit
    circle, the -1 point and each curve's modulus-margin circle (radius 1/Ms about -1)."""
    cyls = list(responses)
    fig, axes = plt.subplots(1, len(cyls), figsize=(6 * len(cyls), 6), squeeze=False)
    t = np.linspace(0, 2 * np.pi, 400)
    for j, c in enumerate(cyls):
        ax = axes[0, j]
        ax.plot(np.cos(t), np.sin(t), ":", color="0.5", lw=0.8)
        ax.plot(-1.0, 0.0, "k+", ms=12, mew=2)
        for i, r in enumerate(responses[c]):
            if not np.isfinite(r.L).any():
                continue
            col = f"C{i % 10}"
            ax.plot(r.L.real, r.L.imag, color=col, lw=1, label=_label(r))
            if math.isfinite(r.margins.ms) and r.margins.ms > 0:
                rho = 1.0 / r.margins.ms
                ax.plot(-1.0 + rho * np.cos(t), rho * np.sin(t), "--", color=col, lw=0.6)
        ax.set_xlim(-radius, radius)
        ax.set_ylim(-radius, radius)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("Re L")
        ax.set_ylabel("Im L")
        ax.set_title(f"{controller}: loop {c} (0.1–100 Hz), circles 1/Ms about −1")
        ax.legend(fontsize=7, loc="upper right")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.09, top=0.94, wspace=0.2)
    return fig
