"""``algo.demos``: the best-known recoveries of training draws (:mod:`.demos`) as an imitation
term in PPO's loss and, with ``warm_start``, in the DAgger warm start's.

At PPO iteration k the term is ``weight * decay**k * mean(((a(s) - a_demo) / half)**2)`` over
a minibatch of ``minibatch_size`` demonstration pairs, a(s) the actor's mean action on the
pair's observation normalised by the run's current observation normaliser, ``half`` the
surfaces' half-travel (the warm start's units). A policy that observes its last command
(``net.action=position_observed`` or ``rate``) reads the pair's observation with the command
applied before it appended; a surface-rate one imitates the rate between consecutive commands,
within the rate limits, in units of the limit. ``decay < 1`` hands the policy back to the
reward over the run (DAPG's schedule, Rajeswaran et al., RSS 2018). Not during the critic-only
iterations that follow a warm start. TensorBoard: ``losses/demo`` (the unweighted error) and
``losses/demo_weight``; once, ``demos/{aircraft,pairs,altitude_lost_p50_ft,
warm_altitude_lost_p50_ft}`` (the handovers'; ``demos/visited_*`` the same of the visited
states). With ``visited`` (a controller),
the states it visits from the same draws (:func:`.demos.visited_aircraft`) are bounded too,
with it among the warm starts, and their pairs added: DAgger's relabelling with the optimiser as
the expert. With ``resets`` (a share), that share of the training episodes starts from a state
of a demonstrated recovery before its recovery, uniform over the samples of all of them
(reference state initialisation: DeepMimic, Peng et al., SIGGRAPH 2018; Nair et al., ICRA
2018), from the first PPO iteration on (the warm start flies the env's own resets); TensorBoard
``demos/reset_states``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import torch

from ..checks import ConfigError
from ..evaluation.bounding import check_warm_starts
from ..outputs import OutputError, check_output_dir
from ..policies.checkpoint import CheckpointError
from .demos import bound_training, demonstrations, resolve_warm
from .schema import KNOT_PERIOD, check_demos_fit, validate_demos
from .teacher import mean_action, normalize_obs

#: Warm-start fractions of :func:`.demos.bound_training` for ``algo.demos``.
DEMO_FRACTIONS: tuple[float, ...] = (0.5, 0.7, 0.85)


class DemoLoss:
    """The demonstration term of one actor (module docstring). ``prepare()`` computes or
    loads the demonstrations (before the warm start); ``loss(iteration)`` is the weighted term
    and its unweighted value."""

    def __init__(
        self,
        actor,
        cfg: Mapping | None,
        env_cfg: Mapping,
        *,
        recurrent: bool = False,
        seed: int = 0,
        command=None,
    ) -> None:
        self.cfg = validate_demos(cfg)
        # the env's find_command_transform (net.action=position_observed or rate): the pairs'
        # observations gain their last command, and a surface-rate actor imitates the rates
        # between commands
        self.command = command
        self.actor, self.env_cfg = actor, dict(env_cfg)
        self.active = self.cfg["n"] > 0
        self.warm_start = self.active and self.cfg["warm_start"]
        self.obs = self.act = None
        self.stats: dict[str, float] = {}
        self.gen = torch.Generator().manual_seed(seed + 4242)
        self.resets = float(self.cfg["resets"])
        self.reset_states: dict[str, torch.Tensor] | None = None
        if not self.active:
            if self.cfg["visited"] is not None:
                raise ConfigError(
                    f"algo.demos.visited={self.cfg['visited']!r} needs algo.demos.n > 0 (the "
                    "draws it flies); got algo.demos.n=0"
                )
            if self.resets > 0:
                raise ConfigError(
                    f"algo.demos.resets={self.resets} needs algo.demos.n > 0 (the recoveries "
                    "whose states it starts from); got algo.demos.n=0"
                )
            return
        check_demos_fit(
            recurrent,
            bool(self.env_cfg.get("throttle")),
            float(self.env_cfg.get("control_period", KNOT_PERIOD)),
        )
        self.warm = [w.strip() for w in self.cfg["warm"].split(",") if w.strip()]
        self._check_builds("warm", self.warm)
        self.visited = self.cfg["visited"]
        if self.visited is not None:
            self.visited = self.visited.strip()
            if not self.visited or "," in self.visited:
                raise ConfigError(
                    f"algo.demos.visited={self.cfg['visited']!r}: one controller (a name or "
                    "rl=PATH), or null"
                )
            self._check_builds("visited", [self.visited])
        if self.cfg["store"] is not None:  # before the bound is computed, not after
            try:
                check_output_dir(self.cfg["store"], "algo.demos.store")
            except OutputError as err:
                raise ConfigError(str(err)) from None
        spec = actor.spec["action"] if "action" in actor.spec.keys() else actor.spec
        self.low, self.high = spec.space.low, spec.space.high
        self.half = (self.high - self.low) / 2

    def _check_builds(self, key: str, specs: list[str]) -> None:
        """harv optimal's own check of ``algo.demos.<key>``'s controllers: one at least, each
        name or path builds; else a :class:`ConfigError` naming the key and its value."""
        try:
            check_warm_starts([resolve_warm(w) for w in specs], DEMO_FRACTIONS, 1)
        except (ValueError, OSError, CheckpointError) as err:
            raise ConfigError(f"algo.demos.{key}={self.cfg[key]!r}: {err}") from None

    def inputs_and_labels(self, pairs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """The actor's raw inputs and labels from :func:`~.demos.demonstrations` pairs: as they
        are for a position actor; with a command transform (``net.action=position_observed``
        or ``rate``) each observation gains the command applied before it, and for ``rate``
        the label is the rate from it to the demonstrated command."""
        obs, act = pairs["observation"], pairs["action"]
        if self.command is None:
            return obs, act
        return self.command.student(obs, pairs["prev_action"], act)

    def prepare(self, log=print) -> dict[str, float]:
        """Bound the training draws (or find their cached file) and fly the demonstrations."""
        if not self.active or self.obs is not None:
            return self.stats
        c, t0 = self.cfg, time.perf_counter()
        # the handovers, then the student's states (the student a warm start of its own)
        sources = [(None, tuple(self.warm))]
        if self.visited is not None:
            known = {resolve_warm(w) for w in self.warm}
            extra = [] if resolve_warm(self.visited) in known else [self.visited]
            sources.append((self.visited, (*self.warm, *extra)))
        obs, act, starts = [], [], []
        for visited, warm in sources:
            record, _ = bound_training(
                self.env_cfg,
                n=c["n"],
                seed=c["seed"],
                warm=warm,
                iterations=c["iterations"],
                fractions=DEMO_FRACTIONS,
                seconds=c["seconds"],
                store=c["store"],
                compile=c["compile"],
                visited=visited,
                log=log,
            )
            try:
                pairs = demonstrations(record, control_period=KNOT_PERIOD, tail_s=c["tail_s"])
            except ValueError as err:
                which = "" if visited is None else f", the states visited by {visited!r}"
                raise ConfigError(
                    f"algo.demos: {err} (n={c['n']}, warm={','.join(warm)!r}{which}, "
                    f"seconds={c['seconds']}: more aircraft, a controller that recovers them, or "
                    "longer flights)"
                ) from None
            o, a = self.inputs_and_labels(pairs)
            obs.append(o), act.append(a)
            before = pairs["before_recovery"]
            starts.append({k: pairs[k][before] for k in ("plant_state", "surfaces", "target")})
            # The demonstrated aircraft's best known against their best warm start's own flight.
            shown = pairs["aircraft"].unique()
            warm_lost = torch.stack(
                [m["altitude_lost_ft"].double()[shown] for m in record["warm_starts"].values()]
            ).nan_to_num(float("inf"))
            tag = "demos/" if visited is None else "demos/visited_"
            self.stats |= {
                f"{tag}aircraft": float(shown.numel()),
                f"{tag}pairs": float(o.shape[0]),
                f"{tag}altitude_lost_p50_ft": float(record["altitude_lost_ft"][shown].median()),
                f"{tag}warm_altitude_lost_p50_ft": float(warm_lost.min(0).values.median()),
            }
        device = self.half.device
        if self.resets > 0:
            self.reset_states = {k: torch.cat([s[k] for s in starts]) for k in starts[0]}
            self.stats["demos/reset_states"] = float(self.reset_states["plant_state"].shape[0])
        self.obs = torch.cat(obs).to(device)
        # The optimiser's commands are within travel; the clamp only guards float rounding.
        self.act = torch.cat(act).to(device).clamp(self.low, self.high)
        st = self.stats
        line = (
            f"demonstrations: {st['demos/pairs']:,.0f} pairs from {st['demos/aircraft']:.0f} "
            f"training aircraft (best known p50 {st['demos/altitude_lost_p50_ft']:,.0f} ft, "
            f"warm starts {st['demos/warm_altitude_lost_p50_ft']:,.0f} ft)"
        )
        if self.visited is not None:
            line += (
                f" and {st['demos/visited_pairs']:,.0f} from {st['demos/visited_aircraft']:.0f} "
                f"states {self.visited} visits (best known p50 "
                f"{st['demos/visited_altitude_lost_p50_ft']:,.0f} ft, warm starts "
                f"{st['demos/visited_warm_altitude_lost_p50_ft']:,.0f} ft)"
            )
        log(f"{line}, {time.perf_counter() - t0:.0f} s")
        return self.stats

    def start_from_demonstrations(self, env) -> None:
        """With ``resets`` > 0, have ``env`` (the training env, or its base) start that share
        of its episodes from the states of the demonstrated recoveries before their recovery
        (:meth:`~harv_torchrl.envs.spin_env.HarvSpinEnv.set_reference_states`). After
        :meth:`prepare`; nothing otherwise."""
        if self.reset_states is None:
            return
        base = getattr(env, "base_env", env)
        r = self.reset_states
        base.set_reference_states(r["plant_state"], r["surfaces"], r["target"], self.resets)

    def weight_at(self, iteration: int) -> float:
        return float(self.cfg["weight"]) * float(self.cfg["decay"]) ** iteration

    def loss(self, obs_norm, weight: float) -> tuple[torch.Tensor, dict[str, float]]:
        """``weight`` times the mean squared error (in half-travel) of the actor's mean action
        on a random minibatch of the pairs, normalised by ``obs_norm`` (the env's)."""
        if self.obs is None:
            raise RuntimeError("DemoLoss.prepare() has not run")
        m = min(int(self.cfg["minibatch_size"]), self.obs.shape[0])
        idx = torch.randint(self.obs.shape[0], (m,), generator=self.gen).to(self.obs.device)
        pred = mean_action(self.actor, normalize_obs(obs_norm, self.obs[idx]))
        err = (((pred - self.act[idx]) / self.half) ** 2).mean()
        return weight * err, {"demo": float(err.detach()), "demo_weight": weight}


__all__ = ["DEMO_FRACTIONS", "KNOT_PERIOD", "DemoLoss"]
