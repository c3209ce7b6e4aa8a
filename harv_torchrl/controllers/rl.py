"""The trained PPO policy as a controller: its deterministic (TanhNormal mode) action."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..policies.networks import Stateful
from ..policies.policy_io import load_policy


class RLController(torch.nn.Module):
    """Policy loaded from a policy file or a run directory (:func:`load_policy`: its
    ``best_policy.pt`` where it has one, else ``policy.pt``; ``info["file"]`` says which);
    reads the raw ``"observation"`` (N, 11), writes ``"action"`` (N, 3) rad, always in
    deterministic mode. A recurrent policy (``net.recurrent``) carries its hidden state itself
    (:class:`Stateful`: zeroed on each aircraft's first step, where ``"time"`` is 0).

    Raises :class:`~harv_torchrl.policies.checkpoint.CheckpointError` for a missing or bad path.
    """

    def __init__(self, *, path: str | Path, device: str = "cpu") -> None:
        super().__init__()
        self.path = str(path)
        policy, self.info = load_policy(path, device=device)
        self.policy = Stateful(policy)
        # What it was trained with: the throttle as a 4th action (and 12th observation) or
        # not. In a throttle env a surface-only policy reads its first 11 entries (the throttle
        # is appended last).
        self.throttle = bool((self.info.get("env_cfg") or {}).get("throttle", False))
        self.n_obs = int(policy[0].module.loc.shape[-1])
        # Act at the rate it was trained at (the evaluation env reads this).
        self.control_period = (self.info.get("env_cfg") or {}).get("control_period")

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            inp = td.select("observation", "time", strict=False).clone(False)
            inp.set("observation", inp["observation"][..., : self.n_obs])
            out = self.policy(inp)
        td.set("action", out["action"].to(td["observation"].dtype))
        return td
