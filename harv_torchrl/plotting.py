"""The paper's figures 3-6 as one twelve-panel figure (V, alpha, beta / p, q, r / mu, gamma, h /
de, da, dr), in the paper's units (ft/s, rad, rad/s, ft), any number of trajectories overlaid."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .scenario import Trajectory  # noqa: E402

PANELS: tuple[tuple[str, str], ...] = (
    ("V", "V (ft/s)"),
    ("alpha", "alpha (rad)"),
    ("beta", "beta (rad)"),
    ("p", "p (rad/s)"),
    ("q", "q (rad/s)"),
    ("r", "r (rad/s)"),
    ("mu", "mu (rad)"),
    ("gamma", "gamma (rad)"),
    ("h", "altitude (ft)"),
    ("de", "stabilator de (rad)"),
    ("da", "aileron da (rad)"),
    ("dr", "rudder dr (rad)"),
)


def twelve_panel(
    trajectories: Mapping[str, Trajectory],
    path: str | Path,
    *,
    title: str | None = None,
    targets: Mapping[str, float] | None = None,
):
    """Write the twelve-panel figure to ``path`` (PNG) and return the matplotlib figure.

    ``targets`` draws dashed reference lines (e.g. ``{"alpha": 0.3, "beta": 0, "mu": 0}``).
    The handover from the pro-spin hold is marked with a vertical dotted line.
    """
    fig, axes = plt.subplots(4, 3, figsize=(13, 11), sharex=True)
    for (name, label), ax in zip(PANELS, axes.flat):
        for tag, traj in trajectories.items():
            ax.plot(
                traj.t.cpu().numpy(), traj.column(name).detach().cpu().numpy(), label=tag, lw=1.1
            )
        handovers = {tr.handover for tr in trajectories.values() if tr.handover is not None}
        for h in handovers:
            ax.axvline(h, color="0.5", ls=":", lw=1)
        if targets and name in targets:
            ax.axhline(targets[name], color="k", ls="--", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    if len(trajectories) > 1:
        axes[0, 0].legend(fontsize=8)
    save_figure(fig, path, title=title)
    return fig


def save_figure(fig, path: str | Path, *, title: str = "") -> Path:
    """Title, tight layout, write ``path`` (PNG, 110 dpi; parent folders made; through
    :func:`~harv_torchrl.outputs.write_atomic`) and close."""
    from .outputs import write_atomic

    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        write_atomic(path, lambda fh: fig.savefig(fh, dpi=110, format="png"))
    finally:
        plt.close(fig)
    return path
