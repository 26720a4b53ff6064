"""Figures of assignment 1: total energy over time (conserved without damping)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..model.numeric import RobotModel
from ..params import get_params
from .figures import register_figures, style

__all__ = ["energy_figure"]


def _plant(run) -> str:
    plant = run.report.get("plant", "course")
    return "gazebo" if plant == "urdf" else plant


@register_figures("a1-passive")
def energy_figure(exp_id, runs) -> dict[str, plt.Figure]:
    """Total energy T + V (J) of each run, computed with that run's plant parameters."""
    fig, ax = plt.subplots(figsize=(7, 3.4), constrained_layout=True)
    for backend, run in runs.items():
        r = run.result
        E = RobotModel(get_params(_plant(run))).total_energy(r.x)
        st = style(backend)
        ax.plot(r.t, E, color=st["color"], ls=st["ls"], lw=st["lw"],
                label=f"{st['label']} ({_plant(run)} parameters)")
        if backend == "model" and np.ptp(E) < 1e-6 * max(abs(E[0]), 1.0):
            ax.annotate(f"drift {np.max(np.abs(E - E[0])):.1e} J", (r.t[-1], E[-1]),
                        ha="right", va="bottom", fontsize=8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("T + V [J]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{exp_id}: total energy")
    return {"energy": fig}
