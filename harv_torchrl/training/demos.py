"""The optimiser as a teacher: demonstrations of best-known recoveries of *training* draws.

``harv optimal`` finds, per aircraft, a surface history that recovers it with about half the
altitude the controllers lose (docs/evaluation.md). This module turns that into training data
(guided policy search in its simplest form, Levine & Koltun, ICML 2013; the demonstration loss of
DAPG, Rajeswaran et al., RSS 2018):

1. :func:`training_aircraft`: ``n`` handovers drawn from the training env's own reset
   distribution (the run's ``env`` config, a generator seed of its own) -- never from the
   held-out scenarios' draws.
2. :func:`bound_training`: their best-known recoveries (:func:`~harv_torchrl.evaluation.
   bounding.best_known`, warm-started by the given controllers), stored as a demonstration file
   under the cache (``$HARV_CACHE_DIR/demos/<key>.pt``, or another ``store``) keyed by the
   optimiser's settings and the plant (:func:`demo_key`), and found for a draw within a float32
   CPU's rounding of its own (:func:`same_draw`). Deterministic for a seed: the draw, the
   restarts' noise and the optimiser are seeded, so a second run finds the first one's file.
   The default run's file ships with the package (:data:`SHIPPED`), found the same way.
3. :func:`demonstrations`: each optimised history re-flown open loop in the evaluation env at
   the policy's control period, as labelled pairs ``(raw observation, commanded surfaces)`` for
   every control step up to the recovery and ``tail_s`` after it (the settled flight the policy
   should also imitate).

With ``visited`` (a controller, the *student*), step 1 is followed by DAgger's relabelling
(Ross, Gordon & Bagnell, AISTATS 2011) with the optimiser as the expert: :func:`visited_aircraft`
flies the student from each handover and keeps its state at one sample drawn before its
recovery, and steps 2-3 bound and demonstrate those states, where the student's own flight goes,
in a file of their own; :class:`DemoLoss` imitates them beside the handovers'.

The PPO side (``algo.demos``, :class:`DemoLoss`) adds ``weight * decay**iteration`` times the
mean squared error of the actor's mean action on a minibatch of these pairs (surface travel in
units of half-travel, as the DAgger warm start) to every PPO minibatch's loss, and, with
``warm_start``, the pairs to the warm start's imitation data.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..analysis.optimal import OptimalConfig
from ..controllers import make_controller
from ..envs.cache import load_data, tensor_problem
from ..envs.config import env_from_config
from ..envs.flight import fly
from ..envs.initial_conditions import cache_dir, plant_fingerprint
from ..evaluation.bounding import best_known
from ..evaluation.bounds import bound_problem
from ..evaluation.open_loop import OpenLoop
from ..evaluation.scenarios import Aircraft, control_period_of, states_env
from ..outputs import warn, write_atomic
from .teacher import raw_observation

#: Version of the stored record (in its key): 2 stores the warm starts' histories too.
DEMO_FORMAT = 2
#: Seconds a demonstration is flown past the bound's own recovery time plus the tail.
REFLIGHT_MARGIN_S = 10.0
#: Generator-seed offset of the demonstration draw: apart from the run's own env seeds.
DEMO_SEED_OFFSET = 7_000_000
#: Seed offset of the visited states' samples (:func:`visited_aircraft`), apart from the draw's.
VISITED_SEED_OFFSET = 31_337
#: Demonstration files shipped with the package (the default run's bound, found like a cached
#: one; read only, never written).
SHIPPED = Path(__file__).resolve().parents[1] / "data" / "demos"
#: The checkout the package lives in (an editable install), for the default's relative paths.
PROJECT_ROOT = Path(__file__).resolve().parents[2]


def training_aircraft(env_cfg: dict, n: int, *, seed: int = 0) -> Aircraft:
    """``n`` handovers of the training distribution ``env_cfg`` (its reset mode, banks and
    mixture), drawn by an env seeded ``DEMO_SEED_OFFSET + seed``."""
    if not 1 <= n <= 4096:
        raise ValueError(f"demos.n must be in [1, 4096] aircraft, got {n}")
    env = env_from_config(
        env_cfg,
        seed=DEMO_SEED_OFFSET + seed,
        num_envs=n,
        compile_plant=False,
        stagger_start=False,
    )
    td = env.reset()
    return Aircraft("training", td["plant_state"].clone(), td["surfaces"].clone())


def visited_samples(began: torch.Tensor, ended: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """The sample of each row's flight that :func:`visited_aircraft` keeps: ``1 + floor(u (L -
    1))``, uniform over ``1 .. L - 1``, with ``L`` the sample where the recovered condition
    began (``began``; -1 for a row that never recovered while flying), else the sample on which
    the row ended (``ended``: its impact or limit, or one past the flight's last sample); 0 (the
    handover) where ``L <= 1``. ``u`` in [0, 1)."""
    last = torch.where(began >= 0, began, ended)
    k = 1 + (u * (last - 1).double()).floor().long()
    return torch.where(last > 1, k, torch.zeros_like(k))


def visited_aircraft(
    aircraft: Aircraft, student: str, *, seed: int = 0, seconds: float = 90.0
) -> Aircraft:
    """The states ``student`` visits from ``aircraft``'s handovers: each one flown by it in the
    nominal evaluation env at its own control period (as :func:`~harv_torchrl.evaluation.
    bounding.best_known` flies its warm starts) for ``seconds``, and its body state and
    surfaces at one sample drawn uniformly between the handover and the sample where its
    recovered condition began (:func:`visited_samples`): for an aircraft that does not recover
    while flying, between the handover and the sample on which it ended (the ground, a limit)
    or the flight's end. An aircraft that recovers and later reaches the ground (the
    evaluation env's ground is a failure) counts as recovered. Deterministic for ``seed``: the
    samples are drawn by a generator of their own, the flight is deterministic. On another CPU
    the chaotic closed-loop flight can pick another sample, so a stored file of visited states
    is found again only on the machine that computed it, or one that flies it the same."""
    ctrl = make_controller(resolve_warm(student))
    period = control_period_of(ctrl)
    n = aircraft.states.shape[0]
    steps = round(seconds / period)
    env = aircraft.env(seconds=seconds, period=period)
    states = torch.empty(n, steps + 1, aircraft.states.shape[1], dtype=torch.float32)
    surfaces = torch.empty(n, steps + 1, 3, dtype=torch.float32)
    alive = torch.ones(n, dtype=torch.bool)
    ended = torch.full((n,), steps + 1)
    began = torch.full((n,), -1)  # the sample where the latched condition began
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for k, td in fly(env, ctrl, steps, fast=False):
            if k:  # ended by a limit or the ground (the last sample's truncation is not)
                hit = alive & td["terminated"].squeeze(-1).cpu()
                ended = torch.where(hit, k, ended)
                alive &= ~hit
            new = alive & td["recovered"].squeeze(-1).cpu() & (began < 0)
            t_rec = td["time_to_recover"].squeeze(-1).double().cpu()
            began = torch.where(new, (t_rec / period).round().long().clamp(min=0), began)
            states[:, k] = td["plant_state"].cpu()
            surfaces[:, k] = td["surfaces"].cpu()
    gen = torch.Generator().manual_seed(VISITED_SEED_OFFSET + seed)
    k = visited_samples(began, ended, torch.rand(n, generator=gen, dtype=torch.float64))
    rows = torch.arange(n)
    return Aircraft("visited", states[rows, k].contiguous(), surfaces[rows, k].contiguous())


#: How far a stored draw may be from today's and still be the same draw: relative to each state
#: column's largest magnitude (a small entry computed from large ones carries their ulps), plus
#: an absolute floor. The training draw is simulated in float32 (its banks' spins), so another
#: CPU (another vector unit, another libm) draws it a few ulps apart: 5e-7 at most between the
#: VM the default's file was computed on and another, while a different draw (another seed,
#: config or distribution) differs at O(1).
DRAW_RTOL, DRAW_ATOL = 1e-4, 1e-6


def demo_prefix(settings: dict) -> str:
    """A hash of the optimiser's settings (the draw's size and seed among them) and the plant:
    the first part of a demonstration file's name, shared by every draw with them."""
    h = hashlib.sha256(json.dumps(settings, sort_keys=True).encode())
    h.update(plant_fingerprint().encode())
    return h.hexdigest()[:12]


def demo_key(aircraft: Aircraft, settings: dict) -> str:
    """A demonstration file's name (without ``.pt``): :func:`demo_prefix` and a hash of the draw
    (states and surfaces, float32). A file is found by its prefix and a draw within
    :data:`DRAW_RTOL` of its own (:func:`same_draw`), so the last bits a CPU changes in a
    simulated draw do not make it stale; a change to the settings, the plant or the draw does."""
    return f"{demo_prefix(settings)}-{_draw_hash(aircraft).hexdigest()[:8]}"


def _draw_hash(aircraft: Aircraft):
    """sha256 of the draw's bytes (states and surfaces, float32)."""
    h = hashlib.sha256(aircraft.states.to(torch.float32).contiguous().numpy().tobytes())
    if aircraft.surfaces is not None:
        h.update(aircraft.surfaces.to(torch.float32).contiguous().numpy().tobytes())
    return h


def same_draw(record: dict, aircraft: Aircraft) -> bool:
    """Whether a stored record's states and initial surfaces are ``aircraft``'s, to within
    :data:`DRAW_RTOL` / :data:`DRAW_ATOL`."""

    def close(a, b):
        if a.shape != b.shape:
            return False
        a, b = a.to(torch.float64), b.to(torch.float64)
        scale = b.abs().amax(0, keepdim=True) if b.ndim > 1 else b.abs().amax()
        return bool(((a - b).abs() <= DRAW_RTOL * scale + DRAW_ATOL).all())

    surfaces, states = aircraft.surfaces, record.get("states")
    return (
        states is not None
        and close(states, aircraft.states)
        and (surfaces is None or close(record["initial_surfaces"], surfaces))
    )


def legacy_key(aircraft: Aircraft, settings: dict) -> str:
    """The name (without ``.pt``) files had before :func:`demo_key`: one hash of the draw's
    bytes, the settings and the plant. Still read, so a store computed then is not recomputed
    on the machine that computed it."""
    h = _draw_hash(aircraft)
    h.update(json.dumps(settings, sort_keys=True).encode())
    h.update(plant_fingerprint().encode())
    return h.hexdigest()[:20]


def _candidates(store: Path | None, names: list[str], prefix: str) -> list[Path]:
    """Files that may hold the draw: its own names first, then any of the same prefix, in the
    store, then in :data:`SHIPPED`."""
    out: list[Path] = []
    for root in (store, SHIPPED):
        if root is None:
            continue
        root = Path(root)
        for found in [*(root / n for n in names), *sorted(root.glob(f"{prefix}-*.pt"))]:
            if found not in out and found.is_file():
                out.append(found)
    return out


def resolve_warm(spec: str) -> str:
    """``spec`` as a controller to build: an ``rl=`` path relative to neither the working
    directory nor anything there, but to the checkout this package lives in (the default's
    ``rl=docs/policies/generalist``), made absolute so a run started elsewhere finds it. The
    key keeps ``spec`` as written, so the shipped file is found from anywhere."""
    name, sep, arg = spec.partition("=")
    if name.strip() != "rl" or not sep or Path(arg).is_absolute() or Path(arg).exists():
        return spec
    here = PROJECT_ROOT / arg
    return f"rl={here}" if here.exists() else spec


def demo_settings(
    n: int, seed: int, warm, iterations: int, fractions, seconds: float, visited=None
) -> dict:
    """What a demonstration file's key records beside the draw and the plant (``visited`` only
    where set, so the handovers' files keep their names)."""
    settings = {
        "format": DEMO_FORMAT,
        "n": n,
        "seed": seed,
        "warm": list(warm),
        "fractions": list(fractions),
        "seconds": seconds,
        "optimal": dataclasses.asdict(OptimalConfig(iterations=iterations)),
    }
    if visited is not None:
        settings["visited"] = visited
    return settings


def bound_training(
    env_cfg: dict,
    *,
    n: int = 128,
    seed: int = 0,
    warm: tuple[str, ...] = ("smc",),
    iterations: int = 150,
    fractions: tuple[float, ...] = (0.5, 0.7, 0.85),
    seconds: float = 90.0,
    store: str | Path | None = None,
    compile: bool = True,
    visited: str | None = None,
    log=print,
) -> tuple[dict, Path | None]:
    """The best-known recoveries of ``n`` training draws (module docstring, steps 1-2): the
    bound record of :func:`best_known` plus ``initial_surfaces`` and ``demo_settings``, read
    from ``store`` (default ``$HARV_CACHE_DIR/demos``; None with the cache off) when it is
    there, written to it otherwise. Returns the record and its path (None with no store).
    ``visited``: bound the states this controller visits from the draws
    (:func:`visited_aircraft`) instead of the draws themselves (a file of its own)."""
    aircraft = training_aircraft(env_cfg, n, seed=seed)
    if visited is not None:
        log(f"demonstrations: the states {visited} visits from {n} training draws")
        aircraft = visited_aircraft(aircraft, visited, seed=seed, seconds=seconds)
    cfg = OptimalConfig(iterations=iterations)
    settings = demo_settings(n, seed, warm, iterations, fractions, seconds, visited)
    if store is None:
        root = cache_dir()
        store = None if root is None else root / "demos"
    name = f"{demo_key(aircraft, settings)}.pt"
    path = None if store is None else Path(store) / name
    names = [name, f"{legacy_key(aircraft, settings)}.pt"]
    for found in _candidates(store, names, demo_prefix(settings)):  # the store, then the package
        record, problem = _read(found, n)
        if problem is None:
            problem = settings_problem(record.get("demo_settings"), settings)
        if problem is not None:
            warn(f"demonstration file {str(found)!r} is not usable ({problem}); skipping it")
        elif same_draw(record, aircraft):
            log(f"demonstrations: {'shipped' if found.parent == SHIPPED else 'cached'} {found}")
            return record, found
    log(f"demonstrations: no stored bound for this draw and settings; computing it ({n} aircraft)")
    result, _ = best_known(
        aircraft,
        [resolve_warm(w) for w in warm],
        cfg,
        fractions=fractions,
        seconds=seconds,
        verify_every=max(iterations, 1),
        compile=compile,
        seed=seed,
        log=log,
    )
    result["initial_surfaces"] = aircraft.surfaces
    result["demo_settings"] = settings
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, lambda fh: torch.save(result, fh))
        log(f"demonstrations: stored {path}")
    return result, path


def settings_problem(stored, settings: dict) -> str | None:
    """None if a record's ``demo_settings`` are ``settings`` (or it has none, as files written
    before they were stored), else which entries differ (the leaves of nested settings, e.g.
    ``optimal.iterations=2 (asked 3)``): a renamed or copied file, or a name that collides, is
    never read as the bound of other settings."""
    if stored is None or stored == settings:
        return None
    if not isinstance(stored, Mapping):
        return f"demo_settings is a {type(stored).__name__}, not a mapping of settings"
    return f"computed with other settings: {', '.join(_differences(stored, settings))}"


def _differences(stored: Mapping, asked: Mapping, prefix: str = "") -> list[str]:
    out = []
    for key in sorted({*stored, *asked}, key=str):
        mine, theirs = stored.get(key), asked.get(key)
        if mine == theirs:
            continue
        if isinstance(mine, Mapping) and isinstance(theirs, Mapping):
            out += _differences(mine, theirs, f"{prefix}{key}.")
        else:
            out.append(f"{prefix}{key}={mine!r} (asked {theirs!r})")
    return out


def _read(path: Path, n: int) -> tuple[dict | None, str | None]:
    """A stored record and None, or None and why it cannot be used: unreadable (truncated, a
    foreign pickle), not a bound of ``n`` aircraft, or without the histories and surfaces."""
    try:
        record = load_data(path)
    except Exception as err:  # any unreadable file is recomputed, never trusted
        return None, f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
    problem = bound_problem(record, n)
    for name, shape in (("commands", (n, None, 3)), ("initial_surfaces", (n, 3))):
        if problem is None:
            problem = tensor_problem(record.get(name), name, shape, dtype=None)
    if problem is None and not isinstance(record.get("source"), list):
        problem = "source is not a list"
    return (record, None) if problem is None else (None, problem)


def demonstrations(
    record: dict, *, control_period: float = 0.1, tail_s: float = 5.0, compile_plant: bool = True
) -> dict[str, torch.Tensor]:
    """Labelled pairs from a bound record's best histories (module docstring, step 3):
    ``observation`` ``(M, 11)`` raw (the eight flight outputs and the target, as the policy's
    observation before its normaliser), ``action`` ``(M, 3)`` rad, ``prev_action`` ``(M, 3)``
    rad (the command applied before it: a surface-rate policy's integrator state),
    ``aircraft`` ``(M,)`` the row each pair came from, in flight order, and the flight at each
    pair: ``plant_state`` ``(M, 13)`` (the body state), ``surfaces`` ``(M, 3)`` rad (as they
    stand before the pair's command), ``target`` ``(M, 3)`` and ``before_recovery`` ``(M,)``
    (the sample lies before the re-flight's recovery: where a training episode may start,
    ``algo.demos.resets``). Only aircraft with a
    stored history (every recovered one of a current bound) whose re-flight here recovers too.
    ``control_period`` is the policy's, and must be the histories' knot period (one pair a knot).
    ``compile_plant``: replay on the ``torch.compile``-d plant (hundreds of steps: the one-off
    compile pays for itself; it falls back to eager where compiling fails)."""
    knot = float(record.get("settings", {}).get("config", {}).get("period", control_period))
    if abs(knot - control_period) > 1e-9:
        raise ValueError(
            f"the histories have {knot} s knots; a policy at {control_period} s cannot imitate "
            "them one pair a knot"
        )
    cmds_all = record["commands"]
    has = record["recovered"] & (cmds_all.abs().sum((1, 2)) > 0)
    idx = has.nonzero().flatten()
    if idx.numel() == 0:
        raise ValueError("the bound record has no recovery with a stored history to demonstrate")
    # The re-flight may recover a little later than the bound's own flight (a warm start's
    # history is its surfaces averaged over each knot): fly on, and cut at its own recovery.
    seconds = float(record["time_to_recover_s"][idx].max()) + tail_s + REFLIGHT_MARGIN_S
    surfaces = record.get("initial_surfaces")
    env = states_env(
        record["states"][idx].float(),
        None if surfaces is None else surfaces[idx].float(),
        seconds=seconds,
        control_period=control_period,
        compile_plant=compile_plant,
    )
    ctrl = OpenLoop(cmds_all[idx].float(), control_period)
    obs, act, prev, times, live, body, surf, target = [], [], [], [], [], [], [], []
    td = env.reset()
    done = torch.zeros(idx.numel(), dtype=torch.bool)
    for _ in range(round(seconds / control_period)):
        times.append(td["time"].squeeze(-1).clone())
        obs.append(raw_observation(td))
        prev.append(td["prev_action"].clone())
        body.append(td["plant_state"].clone())
        surf.append(td["surfaces"].clone())
        target.append(td["target"].clone())
        td = ctrl(td)
        act.append(td["action"].clone())
        live.append(~done)
        td = env.step(td)["next"]
        done = done | td["done"].squeeze(-1)
    recovered = td["recovered"].squeeze(-1)  # the latch of the re-flight, and when it began
    t_rec = td["time_to_recover"].squeeze(-1)
    time = torch.stack(times, 1)
    mask = torch.stack(live, 1) & (time <= (t_rec + tail_s)[:, None])
    mask &= recovered[:, None]  # (aircraft, steps)
    return {
        "observation": torch.stack(obs, 1)[mask],
        "action": torch.stack(act, 1)[mask],
        "prev_action": torch.stack(prev, 1)[mask],
        "aircraft": idx[:, None].expand(mask.shape)[mask],
        "plant_state": torch.stack(body, 1)[mask],
        "surfaces": torch.stack(surf, 1)[mask],
        "target": torch.stack(target, 1)[mask],
        "before_recovery": (time < t_rec[:, None])[mask],
    }


__all__ = [
    "DEMO_FORMAT",
    "DEMO_SEED_OFFSET",
    "VISITED_SEED_OFFSET",
    "DRAW_ATOL",
    "DRAW_RTOL",
    "bound_training",
    "demo_key",
    "demo_prefix",
    "demo_settings",
    "demonstrations",
    "legacy_key",
    "resolve_warm",
    "same_draw",
    "training_aircraft",
    "visited_aircraft",
    "visited_samples",
]
