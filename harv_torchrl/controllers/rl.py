"""The trained PPO policy as a controller: its deterministic (TanhNormal mode) action."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..policies.checkpoint import CheckpointError
from ..policies.networks import RateCommand, Stateful
from ..policies.policy_io import load_policy


class RLController(torch.nn.Module):
    """Policy loaded from a policy file or a run directory (:func:`load_policy`: its
    ``best_policy.pt`` where it has one, else ``policy.pt``; ``info["file"]`` says which);
    reads the raw ``"observation"`` (N, 11), writes ``"action"`` (N, 3) rad (a surface-rate
    policy, ``net.action=rate``, through :class:`RateCommand`, from the env's ``"prev_action"``
    too), always in
    deterministic mode. A recurrent policy (``net.recurrent``) carries its hidden state itself
    (:class:`Stateful`: zeroed on each aircraft's first step, where ``"time"`` is 0).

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
        # A surface-rate policy (net.action=rate) reads its last command too (3 more entries,
        # appended by RateCommand from the env's "prev_action"), and commands positions here.
        self.action = (self.info.get("net_cfg") or {}).get("action", "position")
        n_net = int(policy[0].module.loc.shape[-1])
        self.n_obs = n_net - 3 if self.action == "rate" else n_net
        self.policy = Stateful(policy)
        if self.action == "rate":
            if self.control_period is None:
                raise CheckpointError(
                    f"policy {self.info['file']!r} commands surface rates but its env_cfg "
                    "gives no control_period to integrate them over"
                )
            scale = float(self.info["net_cfg"].get("rate_scale", 1.0))
            self.policy = RateCommand(self.policy, float(self.control_period), scale)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            inp = td.select("observation", "time", "prev_action", strict=False).clone(False)
            inp.set("observation", inp["observation"][..., : self.n_obs])
            out = self.policy(inp)
        td.set("action", out["action"].to(td["observation"].dtype))
        return td
