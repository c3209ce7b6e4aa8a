"""``harv curves``: training curves of several runs side by side, read from their TensorBoard
event files (one panel per tag, one line per run, x = frames)."""

from __future__ import annotations

from pathlib import Path

DEFAULT_TAGS: tuple[str, ...] = (
    "train/recovery_rate",
    "train/altitude_lost_ft",
    "eval/validation_success_rate",
    "eval/validation_altitude_lost_p50_ft",
)


def read_scalars(
    run_dir: str | Path, tags, available: set[str] | None = None
) -> dict[str, tuple[list[int], list[float]]]:
    """``{tag: (steps, values)}`` of a run directory's ``tb/`` events (tags it lacks omitted);
    every scalar tag the events hold is added to ``available`` when given."""
    available = set() if available is None else available
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(Path(run_dir).glob("tb/events.out.tfevents.*"))
    if not files:
        raise ValueError(f"no TensorBoard events under {str(Path(run_dir) / 'tb')!r}")
    out: dict[str, tuple[list[int], list[float]]] = {}
    for f in files:
        ea = EventAccumulator(str(f), size_guidance={"scalars": 0})
        ea.Reload()
        available.update(ea.Tags()["scalars"])
        for tag in tags:
            if tag in ea.Tags()["scalars"]:
                ev = ea.Scalars(tag)
                steps, vals = out.setdefault(tag, ([], []))
                steps += [e.step for e in ev]
                vals += [e.value for e in ev]
    return out


def plot_curves(
    runs: dict[str, str | Path], path: str | Path, *, tags=DEFAULT_TAGS, title: str = ""
) -> Path:
    """One panel per tag, one line per run; writes ``path`` (PNG). A tag that no run logged is a
    ``ValueError`` naming it and the tags there are, before anything is drawn (of
    :data:`DEFAULT_TAGS`, the ones logged are drawn; none logged is the error)."""
    import matplotlib.pyplot as plt

    from ..plotting import save_figure

    available: set[str] = set()
    data = {name: read_scalars(d, tags, available) for name, d in runs.items()}
    if tags is DEFAULT_TAGS:
        tags = tuple(t for t in tags if t in available) or tags
    missing = [t for t in tags if t not in available]
    if missing:
        shown = sorted(available)
        more = f", ... ({len(shown)} in all)" if len(shown) > 12 else ""
        raise ValueError(
            f"--tags {','.join(missing)!r}: no run logged {'it' if len(missing) == 1 else 'them'}; "
            f"scalar tags there: {', '.join(shown[:12]) or 'none'}{more}"
        )
    fig, axes = plt.subplots(1, len(tags), figsize=(4.6 * len(tags), 3.6), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, tag in zip(axes[0], tags):
        for i, (name, scalars) in enumerate(data.items()):
            if tag in scalars:
                steps, vals = scalars[tag]
                ax.plot(
                    [s / 1e6 for s in steps],
                    vals,
                    label=name,
                    lw=1.2,
                    color=colors[i % len(colors)],
                    marker="o" if len(steps) < 20 else None,
                    ms=3,
                )
        ax.set_title(tag, fontsize=10)
        ax.set_xlabel("frames (millions)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    return save_figure(fig, path, title=title)
