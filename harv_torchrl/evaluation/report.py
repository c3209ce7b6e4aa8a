"""``harv evaluate``: run controllers on the seed spin (and optionally the Monte-Carlo and
robustness sets) and write one report directory.

Layout of ``out``::

    index.md                       figures and tables, embedded
    metrics.{md,csv,json}          seed spin, one row / JSON object per controller
    fig3_V_alpha_beta.png ... fig6_de_da_dr.png, twelve_panel.png
    monte_carlo.{md,json}, success_map.png          box upsets (--monte-carlo N or --scenario box)
    robustness.{md,json}, success_map_robust.png    the box with --robustness
    <scenario>.{md,json}, success_map_<scenario>.png          --scenario departures|spins, or
                                                    --initial-states FILE (scenario "states")
    <scenario>_robust.{md,json}, success_map_<scenario>_robust.png   with --robustness

The tables are written by :mod:`.tables`, each batch scenario flown by :func:`.batch.fly_batch`.
"""

from __future__ import annotations

from pathlib import Path

import torch

from ..controllers import controller_names, make_controller
from ..controllers.throttle import ThrottleProcedure
from ..outputs import check_output_dir, refuse_links_in, write_atomic
from .batch import fly_batch
from .bounds import load_bound, ratio
from .figures import paper_figures
from .initial_states import MAX_ROWS, load_initial_states
from .scenarios import (
    EVAL_TARGET_ALPHA,
    SCENARIOS,
    control_period_of,
    scenario_states,
    seed_aircraft,
    seed_env,
    throttle_of,
)
from .simulate import simulate
from .tables import metric_row, write_seed_tables


def parse_scenarios(text: str) -> list[str]:
    """``"seed,departures"`` -> ``["seed", "departures"]``; unknown names are an error."""
    names = [s.strip() for s in str(text).split(",") if s.strip()]
    bad = [s for s in names if s not in SCENARIOS]
    if not names or bad:
        raise ValueError(
            f"--scenario {text!r}: unknown {bad or 'empty'}; choose from {', '.join(SCENARIOS)}"
        )
    return list(dict.fromkeys(names))


#: Most aircraft one batch scenario flies (memory: a 90 s record is ~100 kB an aircraft); also
#: the most rows an ``--initial-states`` file may hold.
MAX_AIRCRAFT: int = MAX_ROWS
#: Largest ``--seed`` (the held-out sets' generator seeds are a base plus it; a negative one
#: could land on training's).
MAX_SEED: int = 2**31 - 1
#: The report files ``harv evaluate`` (re)writes in ``out``: none may be a planted link.
REPORT_SUFFIXES: tuple[str, ...] = (".md", ".json", ".csv", ".png")
#: Longest flight after handover, s.
MAX_SECONDS: float = 600.0


def run_evaluation(
    controllers: list[str],
    out: str | Path,
    *,
    seconds: float = 90.0,
    monte_carlo: int = 0,
    seed: int = 0,
    robustness: bool = False,
    mc_seconds: float | None = None,
    progress: bool = True,
    scenarios: list[str] | None = None,
    n: int = 1000,
    initial_states: str | Path | None = None,
    throttle: bool = False,
) -> dict:
    """Build the controllers (bad names and paths fail here, before any flight), run them and
    write the report into ``out``.

    ``scenarios`` (default ``["seed"]``, plus ``"box"`` when ``monte_carlo`` > 0): the seed
    spin gives the figures and the per-controller table; each batch scenario (``departures``,
    ``spins``, ``box``) flies ``n`` aircraft (``monte_carlo`` for ``box`` when given), and
    ``initial_states`` a user file of states. ``robustness`` adds the robust variant of every
    batch scenario (the box alone, with 1,000 aircraft, when no batch scenario is named).
    ``throttle``: every aircraft has the throttle (``env.throttle``); controllers that command
    surfaces only fly the recovery procedure's throttle (:class:`ThrottleProcedure`: idle, then
    military power once recovered). It is on anyway when a policy was trained with it.
    Returns ``{"seed": rows, "<tag>": summary, ...}`` (tags as the files: ``monte_carlo``,
    ``robustness``, ``departures``, ``departures_robust``, ..., ``states``)."""
    if not 0 < seconds <= MAX_SECONDS:
        raise ValueError(f"--seconds must be in (0, {MAX_SECONDS:g}], got {seconds}")
    if mc_seconds is not None and not 0 < mc_seconds <= MAX_SECONDS:
        raise ValueError(f"--mc-seconds must be in (0, {MAX_SECONDS:g}], got {mc_seconds}")
    if not 0 <= monte_carlo <= MAX_AIRCRAFT:
        raise ValueError(f"--monte-carlo must be in [0, {MAX_AIRCRAFT}], got {monte_carlo}")
    if not 1 <= n <= MAX_AIRCRAFT:
        raise ValueError(f"-n must be in [1, {MAX_AIRCRAFT}] aircraft, got {n}")
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"--seed must be in [0, {MAX_SEED}], got {seed}")
    scenarios = list(["seed"] if scenarios is None else scenarios)
    if not scenarios and initial_states is None and not monte_carlo and not robustness:
        raise ValueError("nothing to evaluate: name a --scenario or --initial-states")
    if monte_carlo and "box" not in scenarios:
        scenarios.append("box")
    check_output_dir(out, create=False)  # made once the controllers are known to be good
    refuse_links_in(out, REPORT_SUFFIXES)
    user_states = (
        load_initial_states(initial_states, max_rows=MAX_AIRCRAFT)
        if initial_states is not None
        else None
    )
    if not controllers:
        raise ValueError("no controllers given; e.g. --controllers smc,pare")
    built = {spec: make_controller(spec) for spec in controllers}
    names = controller_names(controllers)
    built = {names[s]: c for s, c in built.items()}
    throttle = throttle or any(throttle_of(c) for c in built.values())
    if throttle:
        built = {k: (c if throttle_of(c) else ThrottleProcedure(c)) for k, c in built.items()}
    out = check_output_dir(out)
    result: dict = {}
    sections = [
        "# Recovery benchmark\n",
        f"Controllers: {', '.join(f'`{s}`' for s in controllers)}; alpha_d = "
        f"{EVAL_TARGET_ALPHA} rad for every aircraft.\n",
    ]
    if "seed" in scenarios:
        rows, trajs = {}, {}
        for name, ctrl in built.items():
            env = seed_env(
                seconds=seconds, control_period=control_period_of(ctrl), throttle=throttle
            )
            rec = simulate(env, ctrl, progress=progress, desc=f"seed {name}")
            rows[name] = metric_row(rec.metrics())
            trajs[name] = rec.trajectory(0)
        figs = paper_figures(
            trajs, out, targets={"alpha": EVAL_TARGET_ALPHA, "beta": 0.0, "mu": 0.0}
        )
        bound = load_bound(seed_aircraft().states)
        if bound is not None:
            best = bound["altitude_lost_ft"][:1]
            for row in rows.values():
                lost = torch.tensor([row["altitude_lost_ft"]], dtype=torch.float64)
                row["x_best_known"] = float(ratio(lost, best)[0])
            result["seed_best_known_ft"] = float(best[0])
        write_seed_tables(rows, out)
        result["seed"] = rows
        sections += [
            f"Seed spin: s0 at 15,000 ft, 30 s pro-spin hold, handover, "
            f"{seconds:g} s after handover.\n",
            "## Seed spin metrics\n",
            (out / "metrics.md").read_text(),
            "\n(also [metrics.csv](metrics.csv), [metrics.json](metrics.json))\n",
            "## Figures (paper figures 3-6)\n",
        ]
        sections += [f"![{p.stem}]({p.name})\n" for p in figs]
    mc_s = mc_seconds if mc_seconds is not None else seconds
    batches = [s for s in scenarios if s != "seed"]
    if robustness and not batches and user_states is None:
        batches = ["box"]
    jobs = []
    for name in batches:
        size = monte_carlo if (name == "box" and monte_carlo) else n
        states, surfaces = scenario_states(name, size, seed=seed)
        jobs.append((name, states, surfaces, None))
    if user_states is not None:
        jobs.append(("states", user_states, None, str(initial_states)))
    if jobs:
        sections.append("## Batch scenarios\n")
    for name, states, surfaces, source in jobs:
        # The box alone under --robustness (no --monte-carlo, no --scenario box) is the
        # robust variant only, as before; every other scenario is flown nominal, then robust.
        robust_only = name == "box" and not monte_carlo and "box" not in scenarios
        for robust in [True] if robust_only else [False, True] if robustness else [False]:
            tag = (
                ("robustness" if name == "box" else f"{name}_robust")
                if robust
                else ("monte_carlo" if name == "box" else name)
            )
            result[tag], md = fly_batch(
                built,
                name,
                states,
                surfaces,
                seed=seed,
                seconds=mc_s,
                robust=robust,
                progress=progress,
                out=out,
                source=source,
                throttle=throttle,
            )
            sections.append(md)
    write_atomic(out / "index.md", "\n".join(sections))
    return result


__all__ = [
    "MAX_AIRCRAFT",
    "MAX_SEED",
    "MAX_SECONDS",
    "parse_scenarios",
    "run_evaluation",
]
