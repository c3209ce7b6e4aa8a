"""The benchmark report: the ``env`` and ``ppo`` tables (aligned text or ``--markdown``), with
the ratios derived from the measured cells, and the ``--plot`` figure of steps/s vs N. Both
``python -m harv_torchrl.bench {env,ppo,all}`` and ``report FILE`` print through :func:`render`."""

from __future__ import annotations

from pathlib import Path

from .common import si


def _table(cols: list[str], rows: list[list[str]], markdown: bool) -> list[str]:
    if markdown:
        return ["| " + " | ".join(cols) + " |", "|" + "---:|" * len(cols)] + [
            "| " + " | ".join(r) + " |" for r in rows
        ]
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    return [fmt.format(*cols)] + [fmt.format(*r) for r in rows]


def _ratio(x: float) -> str:
    return f"{x:,.2f}x" if x < 10 else f"{x:,.0f}x"


def _mb(v) -> str:
    return "-" if v is None else f"{v:,.0f}"


def render_env(rows: list[dict], markdown: bool) -> list[str]:
    gym = next(r for r in rows if r["kind"] == "gym")["steps_per_s"]
    base = next((r["steps_per_s"] for r in rows if r["kind"] == "numpy"), None)

    def vs(v: float, ref: float | None) -> str:
        return "-" if not ref else f"{v / ref:,.2f}x" if v / ref < 10 else f"{v / ref:,.0f}x"

    body = [
        [
            str(r["n"]),
            r["mode"],
            si(r["steps_per_s"]),
            vs(r["steps_per_s"], base),
            vs(r["steps_per_s"], gym),
            si(r["plant_steps_per_s"]) if r.get("plant_steps_per_s") else "-",
            f"{100 * r['steps_per_s'] / r['plant_steps_per_s']:.0f} %"
            if r.get("plant_steps_per_s")
            else "-",
            f"{r['step_ms']:.2f}",
            "-" if r["first_step_s"] is None else f"{r['first_step_s']:.1f}",
            _mb(r["peak_rss_mb"]),
        ]
        for r in rows
    ]
    return _table(
        [
            "N",
            "env",
            "aircraft steps/s",
            "vs NumPy",
            "vs gym twin",
            "plant alone",
            "env / plant",
            "ms/step call",
            "first step s",
            "peak RSS MiB",
        ],
        body,
        markdown,
    )


def _first(res: dict | None) -> str:
    if not res:
        return "not measured"
    frames = res.get("frames")
    wall = res.get("wall_s")
    if res.get("recovered"):
        return f"{wall:,.0f} s ({si(frames)} frames)"
    if wall is None:
        return "not reached (no batch finished)"
    if res.get("timed_out"):
        budget = res.get("budget_s")
        within = f" of {budget:,.0f} s" if budget else ""
        return f"not reached: budget{within} ran out ({si(frames)} frames by {wall:,.0f} s)"
    return f"not reached in {wall:,.0f} s ({si(frames)} frames)"


def render_ppo(ppo: dict, markdown: bool) -> list[str]:
    ours, sb3, base = ppo["ours"], ppo["sb3"], ppo.get("sb3_numpy")
    body = []
    runs = [
        ("train.py (TorchRL)", ours, ppo.get("first_ours")),
        ("SB3 PPO + Gym twin", sb3, ppo.get("first_sb3")),
    ]
    if base:
        runs.append(("SB3 PPO + NumPy env", base, None))

    def vs(r: dict) -> str:
        return _ratio(r["fps"] / base["fps"])

    for name, r, first in runs:
        body.append(
            [
                name,
                f"{r['num_envs']:,}",
                f"{r['fps']:,.0f}",
                _ratio(r["fps"] / sb3["fps"]),
                vs(r) if base else "-",
                f"{r['frames_per_batch']:,}",
                f"{r['collect_s']:.2f}",
                f"{r['update_s']:.2f}",
                "-" if r["first_iteration_s"] is None else f"{r['first_iteration_s']:.0f}",
                _mb(r["peak_rss_mb"]),
                _first(first),
            ]
        )
    lines = _table(
        [
            "pipeline",
            "aircraft",
            "frames/s",
            "vs SB3 twin",
            "vs SB3 NumPy",
            "frames/batch",
            "collect s/batch",
            "update s/batch",
            "first batch s",
            "peak RSS MiB",
            "first recovering policy",
        ],
        body,
        markdown,
    )
    p = ppo.get("profile")
    if p:
        k = p["steps_per_batch"]
        collect = ours["collect_s"]
        plant, env, pol = (
            k * p["plant_ms"] / 1e3,
            k * p["env_step_ms"] / 1e3,
            k * p["policy_ms"] / 1e3,
        )
        lines += [
            "",
            f"Where one batch of train.py goes ({k} steps of N={p['n']}, "
            f"{p['substeps']} RK4 substeps each): plant {plant:.2f} s "
            f"({p['plant_ms']:.1f} ms/step), rest of the env step "
            f"{max(env - plant, 0.0):.2f} s, policy {pol:.2f} s, collector overhead "
            f"{max(collect - env - pol, 0.0):.2f} s; PPO update "
            f"{ours['update_s']:.2f} s.",
        ]
        fo, fs = ppo.get("first_ours"), ppo.get("first_sb3")
        if fo and fo.get("recovered") and fs and not fs.get("recovered") and fo.get("frames"):
            hours = fo["frames"] / sb3["fps"] / 3600
            lines.append(
                f"SB3 at its measured {sb3['fps']:.0f} frames/s would need "
                f"{hours:,.1f} h for the {si(fo['frames'])} frames train.py used "
                "(an extrapolation, not a measurement)."
            )
    return lines


def render(result: dict, markdown: bool) -> str:
    m = result["machine"]
    head = [
        f"{m['cpu']} | {m['cores']} cores | torch {m['torch']} | threads {m['threads']} | "
        f"device {m['device']} | load {m['load_1min']} at start | "
        f"control period {result['control_period']} s"
    ]
    lines = [("- " if markdown else "") + h for h in head]
    if "env" in result:
        lines += [
            "",
            "Environment (aircraft control steps per second, random actions, resets included):",
            "",
        ] + render_env(result["env"], markdown)
    if "ppo" in result:
        lines += ["", "PPO end to end (256x128 Tanh actor and critic):", ""]
        lines += render_ppo(result["ppo"], markdown)
    lines += ["", f"total {result['total_s']:.0f} s"]
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for mode, style in (("eager", "o-"), ("compile", "s-")):
        pts = sorted((r["n"], r["steps_per_s"]) for r in rows if r["mode"] == mode)
        if pts:
            ax.plot(*zip(*pts), style, label=f"HarvSpinEnv, {mode}")
    gym = next(r for r in rows if r["kind"] == "gym")["steps_per_s"]
    ax.axhline(gym, color="k", ls="--", lw=1, label=f"Gym twin, 1 aircraft ({gym:.0f}/s)")
    base = next((r["steps_per_s"] for r in rows if r["kind"] == "numpy"), None)
    if base:
        ax.axhline(
            base, color="tab:red", ls="-.", lw=1, label=f"NumPy baseline, 1 aircraft ({base:.0f}/s)"
        )
    plant = sorted(
        (r["n"], r["plant_steps_per_s"])
        for r in rows
        if r["mode"] == "compile" and r.get("plant_steps_per_s")
    )
    if plant:
        ax.plot(*zip(*plant), "s:", color="tab:orange", alpha=0.6, label="plant alone, compile")
    ax.set_xscale("log", base=2)
    sizes = sorted({r["n"] for r in rows})
    ax.set_xticks(sizes, [f"{n:,}" for n in sizes])
    ax.set_yscale("log")
    ax.set_xlabel("aircraft N")
    ax.set_ylabel("aircraft control steps per second")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
