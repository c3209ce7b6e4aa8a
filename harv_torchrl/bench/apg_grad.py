"""How the analytic policy gradient grows with the window.

``python -m harv_torchrl.bench.apg_grad [--out PNG]``.

For windows of H control steps, the gradient of the mean H-step return (no critic tail) with
respect to the actor's parameters, from the same spin handovers with the same untrained policy
(``env=spin``, the default reward as it was when the table was made, phase 2's tracking
from the phase switch on; eager plant, one thread). Each aircraft's return is
differentiated on its own too: the median and the 90th percentile of those per-aircraft norms
show how the spread between aircraft grows. Prints a table, and ``--out`` draws it (log
scale). This is what sets ``algo.apg.horizon`` (docs/training.md, "Analytic policy gradients").
"""

from __future__ import annotations

import argparse
import json
import time

import torch


def measure(horizons: list[int], n: int = 32, per_aircraft: int = 8, seed: int = 0) -> list[dict]:
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from ..policies.networks import make_actor_critic
    from ..policies.policy_io import find_obs_norm
    from ..training.builders import make_env
    from .ppo import compose

    cfg = compose(
        [
            "env=spin",
            f"env.num_envs={n}",
            "env.compile_plant=false",
            "env.stagger_start=false",
            "reward.two_phase.tracking_after_recovery=false",
        ]
    )
    torch.manual_seed(seed)
    env = make_env(
        cfg.env,
        cfg.reward,
        gamma=float(cfg.algo.gamma),
        seed=seed,
        action=cfg.net.get("action", "position"),
        rate_scale=float(cfg.net.get("rate_scale", 1.0)),
    )
    actor, _ = make_actor_critic(cfg.net, env, critic_key="privileged")
    norm = find_obs_norm(env)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = env.reset()
        for _ in range(20):
            _, td = env.step_and_maybe_reset(actor(td))
    norm.freeze()
    params = [p for p in actor.parameters() if p.requires_grad]
    rows = []
    for H in horizons:
        env.base_env.set_seed(seed)
        t0 = time.perf_counter()
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            td = env.reset()
            rets = torch.zeros(n)
            for _ in range(H):
                td, nxt = env.step_and_maybe_reset(actor(td))
                rets = rets + td["next", "reward"].squeeze(-1)
                td = nxt
        grads = torch.autograd.grad(
            rets.mean() / H, params, retain_graph=True, allow_unused=True
        )  # the std is unused: deterministic
        total = torch.sqrt(sum((g**2).sum() for g in grads if g is not None))
        each = []
        for i in range(min(per_aircraft, n)):
            g = torch.autograd.grad(
                rets[i] / H, params, retain_graph=i < per_aircraft - 1, allow_unused=True
            )
            each.append(float(torch.sqrt(sum((x**2).sum() for x in g if x is not None))))
        each_t = torch.tensor(each)
        rows.append(
            dict(
                horizon=H,
                grad_norm=float(total),
                per_aircraft_p50=float(each_t.median()),
                per_aircraft_p90=float(torch.quantile(each_t, 0.9)),
                seconds=time.perf_counter() - t0,
            )
        )
    return rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m harv_torchrl.bench.apg_grad", description=__doc__)
    p.add_argument("--horizons", default="1,2,4,8,16,32,64")
    p.add_argument("-n", type=int, default=32, help="aircraft")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=None, help="PNG of gradient norm vs window")
    p.add_argument("--json", default=None, help="write the rows here")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    rows = measure([int(h) for h in args.horizons.split(",")], n=args.n)
    print("| window H (steps) | grad norm, mean return | per aircraft p50 | p90 | s |")
    print("|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['horizon']} | {r['grad_norm']:.3g} | {r['per_aircraft_p50']:.3g} | "
            f"{r['per_aircraft_p90']:.3g} | {r['seconds']:.1f} |"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        h = [r["horizon"] for r in rows]
        ax.plot(h, [r["grad_norm"] for r in rows], "o-", label="mean return over aircraft")
        ax.plot(h, [r["per_aircraft_p50"] for r in rows], "s--", label="one aircraft, median")
        ax.plot(h, [r["per_aircraft_p90"] for r in rows], "^:", label="one aircraft, p90")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("window H (control steps of 0.1 s)")
        ax.set_ylabel("|d(return / H) / d(actor parameters)|")
        ax.set_title("APG gradient norm vs window, seed-spin handovers")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.out, dpi=120)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
