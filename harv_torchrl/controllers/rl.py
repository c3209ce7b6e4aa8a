"""The trained PPO policy as a controller: its deterministic (TanhNormal mode) action."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..policies.checkpoint import CheckpointError
from ..policies.networks import Stateful, command_policy
from ..policies.policy_io import load_policy


class RLController(torch.nn.Module):
    """Policy loaded from a policy file or a run directory (:func:`load_policy`: its
    ``best_policy.pt`` where it has one, else ``policy.pt``; ``info["file"]`` says which);
    reads the raw ``"observation"`` (N, 11), writes ``"action"`` (N, 3) rad (a policy that
    observes its last command, ``net.action=position_observed`` or ``rate``, reads the env's
    ``"prev_action"`` too, through :func:`command_policy`), always in deterministic mode. A
    recurrent policy (``net.recurrent``) carries its hidden state itself (:class:`Stateful`:
    zeroed on each aircraft's first step, where ``"time"`` is 0).

    Raises :class:`~harv_torchrl.policies.checkpoint.CheckpointError` for a missing or bad path.
    """

    def __init__(self, *, path: str | Path, device: str = "cpu") -> None:
        super().__init__()
        self.path = str(path)
        policy, self.info = load_policy(path, device=device)
        env_cfg = self.info.get("env_cfg") or {}
        # What it was trained with: the throttle as a 4th action (and 12th observation) or
        # not. In a throttle env a surface-only policy reads its first 11 entries (the throttle
        # is appended last).
        self.throttle = bool(env_cfg.get("throttle", False))
        # Act at the rate it was trained at (the evaluation env reads this).
        self.control_period = env_cfg.get("control_period")
        # A policy that observes its last command (net.action=position_observed or rate)
        # reads 3 more entries, appended by command_policy from the env's "prev_action"; a
        # surface-rate one integrates its rates into the position commands it writes here.
        self.action = (self.info.get("net_cfg") or {}).get("action", "position")
        n_net = int(policy[0].module.loc.shape[-1])
        self.n_obs = n_net if self.action == "position" else n_net - 3
        scale = float((self.info.get("net_cfg") or {}).get("rate_scale", 1.0))
        try:
            self.policy = command_policy(Stateful(policy), self.action, self.control_period, scale)
        except ValueError as err:  # a rate policy whose env_cfg gives no control_period
            raise CheckpointError(f"policy {self.info['file']!r}: {err}") from None

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            inp = td.select("observation", "time", "prev_action", strict=False).clone(False)
            inp.set("observation", inp["observation"][..., : self.n_obs])
            out = self.policy(inp)
        td.set("action", out["action"].to(td["observation"].dtype))
        return td
