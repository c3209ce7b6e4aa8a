"""``harv optimal``: the best-known recovery of each aircraft, the yardstick for the controllers.

The search (:func:`.bounding.best_known`) flies the warm-start controllers, optimises their
time-compressed surface histories through the plant and re-flies every result open loop
(:class:`.open_loop.OpenLoop`) in the evaluation env; per aircraft the best verified recovery is
the **best known**: an upper bound on the optimum.

The bound file (``bound.pt``: the initial states and, per aircraft, ``altitude_lost_ft``,
``time_to_recover_s``, ``recovered``, ``source``) is also stored under the cache directory, keyed
by the states' hash (:func:`.bounds.bound_key`), where ``harv evaluate`` finds it and prints each
controller's altitude lost as ``x best known``.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from ..analysis.optimal import OptimalConfig
from ..outputs import check_output_dir, refuse_links_in, warn, write_atomic
from .bounding import FRACTIONS, best_known, check_warm_starts
from .bounds import bound_path
from .figures import bound_convergence, paper_figures
from .metrics import json_safe
from .open_loop import OpenLoop, knot_commands
from .report import MAX_SEED
from .scenarios import EVAL_TARGET_ALPHA, SCENARIOS, scenario_aircraft, seed_env
from .simulate import simulate


def run_optimal(
    out: str | Path,
    *,
    scenario: str | None = "seed",
    n: int = 16,
    seed: int = 0,
    initial_states: str | Path | None = None,
    warm: list[str] | None = None,
    cfg: OptimalConfig | None = None,
    fractions: tuple[float, ...] = FRACTIONS,
    restarts: int = 1,
    seconds: float = 90.0,
    verify_every: int = 100,
    compile: bool = True,
    log=print,
) -> dict:
    """``harv optimal``: bound the aircraft, write ``bound.pt``, ``optimal.json`` and (seed)
    the figures of the best-known recovery beside the warm starts'; register the bound in the
    cache for ``harv evaluate``."""
    if scenario is not None and scenario not in SCENARIOS:
        raise ValueError(f"--scenario {scenario!r}: choose one of {', '.join(SCENARIOS)}")
    if not 1 <= n <= 4096:
        raise ValueError(f"-n must be in [1, 4096] aircraft, got {n}")
    warm = list(warm or ["smc", "pare"])
    cfg = OptimalConfig() if cfg is None else cfg
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"--seed must be in [0, {MAX_SEED}], got {seed}")
    check_warm_starts(warm, fractions, restarts)
    out = check_output_dir(out)
    refuse_links_in(out, (".json", ".pt", ".png"))
    aircraft = scenario_aircraft(scenario, n, seed=seed, initial_states=initial_states)
    result, trajs = best_known(
        aircraft,
        warm,
        cfg,
        fractions=fractions,
        restarts=restarts,
        seconds=seconds,
        verify_every=verify_every,
        compile=compile,
        seed=seed,
        log=log,
    )
    write_atomic(out / "bound.pt", lambda fh: torch.save(result, fh))
    cached = bound_path(aircraft.states)
    if cached is not None:
        try:
            cached.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(cached, lambda fh: torch.save(result, fh))
        except OSError as err:  # a read-only cache: the report's bound.pt still holds it
            warn(f"could not store the bound in the cache {str(cached)!r}: {err}")
    summary = {
        "scenario": aircraft.name,
        "n": aircraft.states.shape[0],
        "seed": seed,
        "key": result["key"],
        "settings": result["settings"],
        "best_known": {
            "altitude_lost_ft": result["altitude_lost_ft"].tolist(),
            "time_to_recover_s": result["time_to_recover_s"].tolist(),
            "source": result["source"],
        },
        "warm_starts": {
            k: {kk: vv.tolist() for kk, vv in v.items()} for k, v in result["warm_starts"].items()
        },
        "rows": result["rows"],
        "convergence": {
            "iteration": result["convergence"]["iteration"].tolist(),
            "altitude_lost_ft": result["convergence"]["altitude_lost_ft"].T.tolist(),
        },
    }
    write_atomic(out / "optimal.json", json.dumps(json_safe(summary), indent=2))
    conv = result["convergence"]
    bound_convergence(
        conv["iteration"],
        conv["altitude_lost_ft"],
        out / "convergence.png",
        title=f"Best known, {aircraft.name} ({len(conv['altitude_lost_ft'][0])} aircraft): "
        "convergence (re-flown)",
    )
    if aircraft.name == "seed":  # the warm starts' flights, beside the best known
        if result["commands"].shape[1] > 1 and "optimiser" in result["source"][0]:
            env = seed_env(seconds=seconds, control_period=cfg.period)
            trajs["best known"] = simulate(
                env, OpenLoop(result["commands"][:1], cfg.period)
            ).trajectory(0)
        paper_figures(trajs, out, targets={"alpha": EVAL_TARGET_ALPHA, "beta": 0.0, "mu": 0.0})
    return result


__all__ = ["FRACTIONS", "OpenLoop", "best_known", "knot_commands", "run_optimal"]
