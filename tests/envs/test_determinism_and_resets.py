"""Determinism and partial-reset contracts of ``HarvSpinEnv``.

Every draw goes through the env's own ``torch.Generator``, so the seed alone fixes the initial
states, targets and parameters; given the same actions the whole trajectory is then identical.
A reset with a ``"_reset"`` mask re-draws only the masked aircraft: the others keep flying, and
an aircraft reset again gets a new start (the env serves partial resets from a pool of fresh
starts, drawn again once a row of it has been used).
"""

from __future__ import annotations

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import step_mdp

from harv_torchrl.envs import HarvSpinEnv

N = 3
STEPS = 6
STATE_KEYS = (
    "plant_state",
    "surfaces",
    "prev_action",
    "target",
    "time",
    "h_handover",
    "cond_time",
    "recovered",
    "observation",
    ("params", "mass"),
    ("params", "thrust"),
)


def fixed_actions(steps: int, n: int, seed: int = 0) -> list[torch.Tensor]:
    """Commands uniform in [-0.6, 0.6] rad: inside and beyond the surface limits."""
    g = torch.Generator().manual_seed(seed)
    return [1.2 * torch.rand(n, 3, generator=g) - 0.6 for _ in range(steps)]


def trajectory(env: HarvSpinEnv, actions: list[torch.Tensor]):
    """The stacked ``next`` tensordicts of stepping ``env`` from a reset with ``actions``."""
    td = env.reset()
    out = [td.clone()]
    for a in actions:
        td["action"] = a
        td = env.step(td)
        out.append(td["next"].clone())
        td = step_mdp(td)
    return out


def upset_env(seed: int, **kw) -> HarvSpinEnv:
    return HarvSpinEnv(
        num_envs=N,
        reset_mode="upset",
        target_alpha=None,
        seed=seed,
        param_spread={"coef": 0.1, "mass": 0.05},
        **kw,
    )


def test_same_seed_and_actions_give_identical_trajectories():
    actions = fixed_actions(STEPS, N)
    first = trajectory(upset_env(7), actions)
    reseeded = upset_env(99)
    reseeded.set_seed(7)  # set_seed on a used env restarts the same stream
    for other in (trajectory(upset_env(7), actions), trajectory(reseeded, actions)):
        for a, b in zip(first, other):
            for key in STATE_KEYS + (("reward_terms", "rate_sq"), "applied_action"):
                assert torch.equal(a[key], b[key]), key


def test_different_seeds_give_different_initial_states():
    a, b = upset_env(7).reset(), upset_env(8).reset()
    # each row's state, target and parameters are continuous draws: all differ
    for key in ("plant_state", "target", ("params", "coef_scale")):
        assert (a[key] != b[key]).any(-1).all(), key


@pytest.mark.parametrize(
    "select_reset_only", [False, True], ids=["full_state_given", "reset_keys_only"]
)
def test_partial_reset_redraws_only_masked_envs(select_reset_only):
    env = HarvSpinEnv(num_envs=4, reset_mode="upset", seed=1)
    td = env.reset()
    for a in fixed_actions(3, 4):
        td["action"] = a
        td = step_mdp(env.step(td))
    before = td.clone()
    mask = torch.tensor([[True], [False], [True], [False]])
    td["_reset"] = mask
    # select_reset_only=True is how rollouts and collectors call it (state keys stripped)
    after = env.reset(td, select_reset_only=select_reset_only)

    kept, redrawn = [1, 3], [0, 2]
    for key in STATE_KEYS:
        assert torch.equal(after[key][kept], before[key][kept]), key
    assert (after["time"][redrawn] == 0).all()
    assert (after["plant_state"][redrawn] != before["plant_state"][redrawn]).any(-1).all()
    assert (before["time"][kept] > 0).all() and not after["done"].any()


def test_an_aircraft_reset_twice_gets_two_new_starts_and_a_seed_fixes_them_all():
    def starts(seed):
        env = HarvSpinEnv(num_envs=4, reset_mode="upset", seed=seed)
        td = env.reset()
        out = [td["plant_state"].clone()]
        for rows in ([0, 2], [1], [0], [0, 3]):  # row 0 three times
            td = td.clone()
            td["_reset"] = torch.zeros(4, 1, dtype=torch.bool)
            td["_reset"][rows] = True
            td = env.reset(td, select_reset_only=True)
            out.append(td["plant_state"].clone())
        return torch.stack(out)

    a = starts(2)
    row0 = a[[0, 1, 3, 4], 0]  # the first start, then three resets
    assert all(not torch.equal(row0[i], row0[j]) for i in range(4) for j in range(i))
    assert torch.equal(a[1, 1], a[0, 1]) and torch.equal(a[3, 3], a[0, 3])  # not reset: kept
    assert torch.equal(a, starts(2)) and not torch.equal(a, starts(5))


def test_collector_resets_only_the_envs_whose_episode_ended():
    # Default upsets with random commands: some aircraft leave the alpha envelope within 2 s,
    # others do not (seed 3 ends rows 1 and 3 near steps 18-20).
    env = HarvSpinEnv(num_envs=4, reset_mode="upset", seed=3)
    with torch.random.fork_rng():
        torch.manual_seed(0)  # the random policy draws from the global generator
        collector = Collector(env, policy=None, frames_per_batch=4 * 40, total_frames=4 * 40)
        batch = next(iter(collector))
        collector.shutdown()

    assert batch.shape == torch.Size([4, 40])  # (env, time)
    done = batch["next", "done"][..., 0]
    partial = done[:, :-1].any(0) & ~done[:, :-1].all(0)
    assert partial.any(), "no step where some but not all episodes ended"
    for t in partial.nonzero().flatten().tolist():
        ended, going = done[:, t], ~done[:, t]
        # ended envs restart at time 0; the others continue from their own next state
        assert (batch["time"][ended, t + 1] == 0).all()
        assert torch.equal(
            batch["plant_state"][going, t + 1], batch["next", "plant_state"][going, t]
        )
        torch.testing.assert_close(batch["time"][going, t + 1], batch["next", "time"][going, t])


def test_a_share_of_the_fresh_starts_begins_at_the_reference_states():
    """``set_reference_states`` (``algo.demos.resets``): each reset starts from a reference
    state with the share's probability, with that state's surfaces and target; the others are
    the draws the same seed makes without them; a share of 0 draws nothing at all."""
    n, share = 4000, 0.3
    refs = HarvSpinEnv(num_envs=3, reset_mode="upset", seed=9).reset()["plant_state"]
    surfaces = torch.tensor([[0.1, 0.2, 0.3], [-0.1, 0.0, 0.05], [0.0, -0.2, 0.1]])
    targets = torch.tensor([[0.3, 0.0, 0.0], [0.1, 0.0, 0.0], [0.5, 0.0, 0.0]])
    spread = {"param_spread": {"coef": 0.2, "mass": 0.2, "inertia": 0.2}}
    plain = HarvSpinEnv(num_envs=n, reset_mode="upset", seed=0, **spread).reset()
    env = HarvSpinEnv(num_envs=n, reset_mode="upset", seed=0, **spread)
    env.set_reference_states(refs, surfaces, targets, share)
    td = env.reset()
    same = (td["plant_state"][:, None, :] == refs[None]).all(-1)  # (n, 3)
    hit = same.any(-1)
    assert abs(float(hit.float().mean()) - share) < 0.03  # 4 binomial standard deviations
    which = same.float().argmax(-1)[hit]
    assert set(which.tolist()) == {0, 1, 2}
    assert torch.equal(td["surfaces"][hit], surfaces[which])
    assert torch.equal(td["prev_action"][hit], surfaces[which])
    assert torch.equal(td["target"][hit], targets[which])
    assert torch.equal(td["h_handover"][hit, 0], refs[which, -1])  # altitude lost from there
    assert torch.equal(td["plant_state"][~hit], plain["plant_state"][~hit])
    assert torch.equal(td["target"][~hit], plain["target"][~hit])
    off = HarvSpinEnv(num_envs=n, reset_mode="upset", seed=0, **spread)
    off.set_reference_states(refs, surfaces, targets, 0.0)
    td_off = off.reset()
    for key in ("plant_state", "target", "time_limit"):
        assert torch.equal(td_off[key], plain[key])
    assert torch.equal(td_off["params", "coef_scale"], plain["params", "coef_scale"])
    assert not torch.equal(td["params", "coef_scale"], plain["params", "coef_scale"])
    # a partial reset after the references are set draws from them (the pool of fresh
    # starts drawn before is dropped); the rows not reset keep their flight
    few = HarvSpinEnv(num_envs=6, reset_mode="upset", seed=1)
    first = few.reset()
    mask = torch.tensor([True, True, False, False, False, False])
    few.reset(first.clone().set("_reset", mask[:, None]))  # the pool is drawn here
    few.set_reference_states(refs, surfaces, targets, 1.0)
    again = few.reset(first.clone().set("_reset", mask[:, None]))
    on_ref = (again["plant_state"][:, None, :] == refs[None]).all(-1).any(-1)
    assert on_ref.tolist() == mask.tolist()
    assert torch.equal(again["plant_state"][~mask], first["plant_state"][~mask])
    # share 0 set after the pool was drawn keeps it: the next partial reset is the twin's
    twins = [HarvSpinEnv(num_envs=6, reset_mode="upset", seed=1) for _ in range(2)]
    starts = [env.reset() for env in twins]
    for env, td in zip(twins, starts, strict=True):
        env.reset(td.clone().set("_reset", mask[:, None]))  # the pool is drawn here
    twins[0].set_reference_states(refs, surfaces, targets, 0.0)
    other = ~mask
    nxt = [
        env.reset(td.clone().set("_reset", other[:, None]))["plant_state"]
        for env, td in zip(twins, starts, strict=True)
    ]
    assert torch.equal(nxt[0], nxt[1])
    with pytest.raises(ValueError, match=r"share must be in \[0, 1\], got 1.5"):
        env.set_reference_states(refs, surfaces, targets, 1.5)
    with pytest.raises(ValueError, match=r"\(M, 13\) body states .* got \(\(3, 13\), \(2, 3\)"):
        env.set_reference_states(refs, surfaces[:2], targets, share)
