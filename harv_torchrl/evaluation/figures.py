"""The paper's figures 3-6 (one PNG each, every controller overlaid) and the Monte-Carlo
success map."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from ..dynamics import RAD2DEG  # noqa: E402
from ..dynamics.state import OUT  # noqa: E402
from ..plotting import PANELS, save_figure, twelve_panel  # noqa: E402
from ..scenario import Trajectory  # noqa: E402

#: Paper figure number -> the three panels it shows.
PAPER_FIGURES: dict[int, tuple[str, str, str]] = {
    3: ("V", "alpha", "beta"),
    4: ("p", "q", "r"),
    5: ("mu", "gamma", "h"),
    6: ("de", "da", "dr"),
}
_LABELS = dict(PANELS)


def paper_figures(
    trajectories: Mapping[str, Trajectory],
    out_dir: str | Path,
    *,
    targets: Mapping[str, float] | None = None,
) -> list[Path]:
    """Write ``fig3_V_alpha_beta.png`` ... ``fig6_de_da_dr.png`` and ``twelve_panel.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for num, names in PAPER_FIGURES.items():
        fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
        for name, ax in zip(names, axes):
            for tag, tr in trajectories.items():
                ax.plot(tr.t.numpy(), tr.column(name).numpy(), label=tag, lw=1.1)
            if targets and name in targets:
                ax.axhline(targets[name], color="k", ls="--", lw=0.8)
            ax.set_ylabel(_LABELS[name])
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        axes[-1].set_xlabel("time (s); handover from the pro-spin hold at 30 s")
        path = out / f"fig{num}_{'_'.join(names)}.png"
        paths.append(save_figure(fig, path, title=f"Paper figure {num}: {', '.join(names)}"))
    path = out / "twelve_panel.png"
    twelve_panel(
        trajectories,
        path,
        targets=targets,
        title="Seed spin: 30 s pro-spin hold, then each controller",
    )
    return [*paths, path]


def success_map(
    initial: torch.Tensor,
    recovered: Mapping[str, torch.Tensor],
    path: str | Path,
    *,
    title: str = "",
) -> Path:
    """Scatter of initial alpha (deg) vs initial yaw rate r (rad/s), green = recovered, one
    panel per controller. ``initial`` ``(N, 13)`` outputs at the start; ``recovered`` ``(N,)``."""
    names = list(recovered)
    fig, axes = plt.subplots(
        1, len(names), figsize=(4.5 * len(names), 4), squeeze=False, sharey=True
    )
    alpha = (initial[:, OUT["alpha"]] * RAD2DEG).numpy()
    r = initial[:, OUT["r"]].numpy()
    for ax, name in zip(axes[0], names):
        ok = recovered[name].numpy()
        ax.scatter(alpha[~ok], r[~ok], s=6, c="tab:red", label="not recovered")
        ax.scatter(alpha[ok], r[ok], s=6, c="tab:green", label="recovered")
        ax.set_title(f"{name}: {ok.mean() * 100:.1f} % recovered")
        ax.set_xlabel("initial alpha (deg)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("initial yaw rate r (rad/s)")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    return save_figure(fig, path, title=title)


def bound_convergence(
    iteration: torch.Tensor, altitude_lost_ft: torch.Tensor, path: str | Path, *, title: str = ""
) -> Path:
    """The bound's convergence: per aircraft, the verified best altitude lost had the optimiser
    stopped at each ``iteration`` (``altitude_lost_ft`` ``(marks, n)``, NaN where none is known),
    as a share of its value at the first mark (the best warm start's own flight), median and
    10-90 % band over the aircraft with a positive loss at both ends."""
    it = iteration.numpy()
    start, end = altitude_lost_ft[0], altitude_lost_ft[-1]
    ok = (start > 0) & (end > 0)  # NaN compares False: both ends known and positive
    fig, ax = plt.subplots(figsize=(6.5, 4))
    if ok.any():
        share = altitude_lost_ft[:, ok].double() / start[ok].double()
        q = share.quantile(torch.tensor([0.1, 0.5, 0.9], dtype=torch.float64), 1).numpy()
        ax.fill_between(it, q[0], q[2], alpha=0.25, label="10-90 % of aircraft")
        ax.plot(it, q[1], lw=2, label="median")
    ax.set_xlabel("optimiser iteration")
    ax.set_ylabel("best known altitude lost / best warm start's")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path, title=title)
