"""How far plain behaviour cloning of the optimiser's demonstrations gets, by the number of
demonstrated aircraft.

``python -m harv_torchrl.bench.imitation --fit 1,2,3,4 --test 0 [--sizes 32,64,128,512]``

Each bank is a bound of 128 draws of the default run's training distribution by
:func:`~harv_torchrl.training.demos.bound_training`, ``algo.demos``' own (the draw seeded by
the bank's number, cached under ``$HARV_CACHE_DIR/demos`` or ``--store``), with one warm
start and one fraction by default where a run's ``algo.demos`` uses three fractions.

For each size, a state-feedback MLP (the policy's 256x128 tanh layers, a tanh on
the output, surfaces in half-travel) is fitted by least squares to the pairs of the first
``size`` aircraft of the ``--fit`` banks, and then flies, closed loop on the nominal plant with
ideal surfaces as the bounds were computed:

- the aircraft it was fitted on (does a state-feedback law reproduce the open-loop optima?);
- the ``--test`` banks' aircraft, training draws it never saw (does it generalise?);
- with ``--benchmark``, the bounded held-out batch (100 departures and 50 developed spins of
  ``harv evaluate --seed 2``, 90 s), against the stored bound, as ``harv evaluate`` reports it.

``--compare`` flies named controllers (e.g. ``smc,rl=docs/policies/smooth/seed0``) on the same
test and held-out aircraft.

Per flight: the share recovered and the median of the per-aircraft ratio to the aircraft's
own best known (over those recovered), and the surface total variation. The fits choose
nothing: there is no early stopping, and the held-out batch is only reported.
(docs/experiments.md, "Imitating the optimiser").
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from ..dynamics.actuators import surface_bounds
from ..outputs import write_atomic
from ..training.schema import KNOT_PERIOD


def fit(obs: torch.Tensor, act: torch.Tensor, low, high, *, epochs: int, seed: int = 0):
    """A tanh MLP ``obs (M, 11) -> surfaces (M, 3)`` rad fitted by Adam to the mean squared
    error in half-travel; returns ``(policy, loss)`` with ``policy(raw_obs) -> surfaces``."""
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    mid, half = (high + low) / 2, (high - low) / 2
    loc, scale = obs.mean(0), obs.std(0).clamp_min(1e-6)
    net = torch.nn.Sequential(
        torch.nn.Linear(obs.shape[-1], 256),
        torch.nn.Tanh(),
        torch.nn.Linear(256, 128),
        torch.nn.Tanh(),
        torch.nn.Linear(128, 3),
    )
    x, y = (obs - loc) / scale, (act - mid) / half
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    for _ in range(epochs):
        order = torch.randperm(x.shape[0], generator=gen)
        for i in range(0, x.shape[0], 256):
            j = order[i : i + 256]
            loss = ((torch.tanh(net(x[j])) - y[j]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()

    @torch.no_grad()
    def policy(raw: torch.Tensor) -> torch.Tensor:
        return mid + half * torch.tanh(net((raw - loc) / scale))

    with torch.no_grad():
        final = float(((torch.tanh(net(x)) - y) ** 2).mean())
    return policy, final


class Cloned:
    """A :func:`fit` policy as a controller of the evaluation env, at the demonstrations' knot
    period."""

    control_period = KNOT_PERIOD

    def __init__(self, policy):
        self.policy = policy

    def __call__(self, td):
        from ..training.teacher import raw_observation

        td["action"] = self.policy(raw_observation(td)).to(td["plant_state"].dtype)
        return td


def fly(controller, states, surfaces, bound, *, seconds: float) -> dict:
    """Recovered share, the median per-aircraft ratio to ``bound`` (over the aircraft with a
    recovery and a finite bound, interpolated as ``harv evaluate`` reports it) and the median
    surface total variation of ``controller`` (e.g. a :class:`Cloned` fit) flying ``states``
    at its own control period on the nominal plant with ideal surfaces."""
    from ..evaluation.bounds import ratio
    from ..evaluation.scenarios import control_period_of, states_env
    from ..evaluation.simulate import simulate
    from ..evaluation.tables import percentiles

    surf = None if surfaces is None else surfaces.float()
    env = states_env(
        states.float(), surf, seconds=seconds, control_period=control_period_of(controller)
    )
    m = simulate(env, controller, progress=False).metrics()
    ok = m["recovered"]
    lost = m["altitude_lost_ft"].double()
    return {
        "aircraft": int(states.shape[0]),
        "recovered": float(ok.double().mean()),
        "ratio_p50": percentiles(ratio(lost, bound.double()))["p50"],
        "tv_p50_rad": percentiles(m["control_total_variation"])["p50"],
    }


def banks(seeds, *, warm, iterations, fractions, store=None, log=print) -> list[dict]:
    """The bound records of the banks ``seeds`` (computed once, then cached)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from .. import CONF_DIR
    from ..training.demos import bound_training

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        env_cfg = OmegaConf.to_container(compose(config_name="config").env, resolve=True)
    out = []
    for s in seeds:
        torch._dynamo.reset()  # a fresh compile per bank (else the recompile limit, then eager)
        t0 = time.perf_counter()
        rec, path = bound_training(
            env_cfg,
            n=128,
            seed=s,
            warm=tuple(warm),
            iterations=iterations,
            fractions=tuple(fractions),
            store=store,
            log=lambda *a: None,
        )
        log(f"bank {s}: {path} ({time.perf_counter() - t0:.0f} s)")
        out.append(rec)
    return out


def pairs(records: list[dict], limit: int | None = None):
    """Demonstration pairs of the first ``limit`` demonstrated aircraft of ``records`` (all
    with None) and those aircraft's states, surfaces and best known."""
    from ..training.demos import demonstrations

    obs, act, states, surf, bound = [], [], [], [], []
    left = limit
    for rec in records:
        d = demonstrations(rec)
        rows = d["aircraft"].unique()  # sorted
        if left is not None:
            rows = rows[:left]
            left -= rows.numel()
        keep = torch.isin(d["aircraft"], rows)
        obs.append(d["observation"][keep])
        act.append(d["action"][keep])
        states.append(rec["states"][rows])
        surf.append(rec["initial_surfaces"][rows])
        bound.append(rec["altitude_lost_ft"][rows])
        if left is not None and left <= 0:
            break
    return (
        torch.cat(obs).float(),
        torch.cat(act).float(),
        torch.cat(states),
        torch.cat(surf),
        torch.cat(bound),
    )


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fit", default="1,2,3,4", help="banks (draw seeds) the fits use")
    ap.add_argument("--test", default="0", help="banks never fitted, flown to test")
    ap.add_argument("--sizes", default="", help="demonstrated aircraft per fit (default: all)")
    ap.add_argument("--warm", default="rl=docs/policies/smooth/seed0")
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--fractions", default="0.7")
    ap.add_argument("--store", default=None, help="bank folder (default: the demos cache)")
    ap.add_argument("--epochs", type=int, default=200)
    ap.add_argument("--benchmark", action="store_true", help="fly the bounded held-out batch too")
    ap.add_argument(
        "--compare", default="", help="controllers flown on the same aircraft, comma-separated"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    ints = lambda s: [int(x) for x in s.split(",") if x.strip()]  # noqa: E731
    kw = dict(
        warm=args.warm.split(","),
        iterations=args.iterations,
        fractions=[float(f) for f in args.fractions.split(",")],
        store=args.store,
    )
    fit_recs, test_recs = banks(ints(args.fit), **kw), banks(ints(args.test), **kw)
    t_obs, t_act, t_x, t_u, t_b = pairs(test_recs)
    low, high = surface_bounds(dtype=torch.float32)
    bench = _benchmark() if args.benchmark else {}
    sizes = ints(args.sizes) or [None]
    if any(size <= 0 for size in sizes if size is not None):
        raise SystemExit(f"--sizes must be positive aircraft counts, got {args.sizes!r}")
    rows = []
    for spec in [c for c in args.compare.split(",") if c.strip()]:
        from ..controllers import make_controller

        ctrl = make_controller(spec)
        row = {"controller": spec, "test": fly(ctrl, t_x, t_u, t_b, seconds=60.0)}
        for name, (states, surfaces, bound) in bench.items():
            row[name] = fly(ctrl, states, surfaces, bound, seconds=90.0)
        rows.append(row)
        print(json.dumps(row), flush=True)
    for size in sizes:
        obs, act, x, u, b = pairs(fit_recs, size)
        t0 = time.perf_counter()
        policy, loss = fit(obs, act, low, high, epochs=args.epochs, seed=args.seed)
        half = (high - low) / 2
        test_loss = float(((policy(t_obs) - t_act) / half).pow(2).mean())
        row = {
            "aircraft": int(x.shape[0]),
            "pairs": int(obs.shape[0]),
            "fit_s": round(time.perf_counter() - t0, 1),
            "loss": loss,
            "test_loss": test_loss,
            "fitted": fly(Cloned(policy), x, u, b, seconds=60.0),
            "test": fly(Cloned(policy), t_x, t_u, t_b, seconds=60.0),
        }
        for name, (states, surfaces, bound) in bench.items():
            row[name] = fly(Cloned(policy), states, surfaces, bound, seconds=90.0)
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.json:
        write_atomic(args.json, json.dumps(rows, indent=1))


def _benchmark() -> dict:
    from ..evaluation.bounds import load_bound
    from ..evaluation.scenarios import scenario_states

    out = {}
    for name, n in (("departures", 100), ("spins", 50)):
        x, u = scenario_states(name, n, seed=2)
        bound = load_bound(x)
        if bound is None:
            raise SystemExit(f"--benchmark: no stored bound for the {n} held-out {name}")
        out[name] = (x, u, bound["altitude_lost_ft"])
    return out


if __name__ == "__main__":
    main()
