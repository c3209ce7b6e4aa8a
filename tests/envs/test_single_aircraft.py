"""The Gymnasium twin's single-aircraft fast path (:mod:`harv_torchrl.envs.single`) is the
batched env: flown side by side from the same handover, each in its own closed loop, every
observation, reward part, flag and recovery figure agrees with ``HarvSpinEnv(num_envs=1)`` in
float64 to 1e-6, over a 24 s flight (PARE recovers from the seed spin and flies on; 60 s in
the opt-in ``-m slow`` run), through a failure, and with every env option that changes the step.

The loop is closed on each side's own observations, so the check is the one a user relies on:
the fast path's differences (float64 rounding, and the float32 action the twin takes) do not
grow. PARE is the controller because its loop is contracting; a learned policy that chatters
after its pull-out would amplify a 1e-8 difference in a few seconds whatever the plant.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import step_mdp

from harv_torchrl.dynamics import DEG
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.envs.gym_env import HarvSpinGymEnv
from harv_torchrl.transforms import reward_transforms

from ._states import at_state

#: Every built-in reward transform: the paper's two-phase reward and shaping, the action-rate
#: penalty and the relative altitude cost.
REWARD = dict(
    name="pbrs",
    gamma=0.995,
    action_rate={"weight": 0.01},
    altitude={"weight": 300.0, "scale_ft": 300.0},
)


def _pair(reward: dict = REWARD, **env_kwargs):
    """The fast twin and the batched env (the same ``reward`` transforms), float64, the same
    seed."""
    opts = dict(reward)
    name, gamma = opts.pop("name"), opts.pop("gamma")
    kw = dict(dtype=torch.float64, seed=3, **env_kwargs)
    twin = HarvSpinGymEnv(reward=name, gamma=gamma, reward_options=opts, fast=True, **kw)
    assert twin.fast
    ref = TransformedEnv(
        HarvSpinEnv(num_envs=1, **kw), reward_transforms(name, gamma=gamma, **opts)
    )
    return twin, ref


def _fly(twin, ref, controller, steps: int):
    """Fly both, each on its own observations, comparing every step; returns the last info."""
    obs, _ = twin.reset(seed=11)
    ref.set_seed(11)
    td = ref.reset()
    np.testing.assert_allclose(obs, td["observation"][0].float().numpy(), rtol=0, atol=1e-6)
    worst = 0.0
    for k in range(steps):
        a_twin = controller(obs, k)
        a_ref = controller(td["observation"][0].numpy(), k)
        obs, reward, terminated, truncated, info = twin.step(a_twin)
        td["action"] = torch.from_numpy(a_ref.astype(np.float64)).reshape(1, -1)
        td = ref.step(td)
        nxt = td["next"]
        x_ref = nxt["observation"][0].numpy()
        # relative where large (V, ft/s), absolute in rad and rad/s
        err = float((np.abs(obs - x_ref) / np.maximum(np.abs(x_ref), 1.0)).max())
        worst = max(worst, err)
        assert err < 1e-6, (k, err)
        assert reward == pytest.approx(nxt["reward"].item(), rel=1e-6, abs=1e-6), k
        for part, value in nxt["reward_parts"].items():
            assert info[f"reward/{part}"] == pytest.approx(value.item(), rel=1e-6, abs=1e-6)
        terms = twin._fast.state["reward_terms"]
        for name, value in nxt["reward_terms"].items():  # every term, used or not
            # the sink rate in ft/s is V sin(gamma): its tolerance scales with V, as the
            # observation's does
            scale = abs(nxt["flight", "V"].item()) if name == "sink_rate" else 1.0
            assert terms[name] == pytest.approx(value.item(), rel=1e-6, abs=1e-6 * scale), (
                k,
                name,
            )
        assert (terminated, truncated) == (nxt["terminated"].item(), nxt["truncated"].item()), k
        _same_tensordict(twin._fast.tensordict(), nxt, k)
        assert info["recovered"] == nxt["recovered"].item(), k
        assert info["termination_reason"] == twin._info(nxt)["termination_reason"], k
        for key in ("time", "altitude_loss", "time_to_recover", "altitude_lost"):
            assert info[key] == pytest.approx(nxt[key].item(), rel=1e-6, abs=1e-6), (k, key)
        if terminated or truncated:
            return info, k + 1, worst
        td = step_mdp(td)
    return info, steps, worst


def _same_tensordict(fast, ref, k: int) -> None:
    """Every entry of the fast path's tensordict (what ``simulate`` records and a controller
    reads) is the base env's: flags and reasons exactly, numbers to 1e-6 (relative where
    large, the sink rate scaled with V as above)."""
    keys = set(fast.keys(True, True)) - {"reward"}
    assert keys == set(ref.keys(True, True)) - {"reward", "reward_parts"} - {
        ("reward_parts", p) for p in ref["reward_parts"].keys()
    }, k
    for key in keys:
        a, b = fast.get(key), ref.get(key)
        assert a.shape == b.shape and a.dtype == b.dtype, (k, key)
        if not a.is_floating_point():
            assert torch.equal(a, b), (k, key)
            continue
        scale = b.abs().clamp_min(1.0)
        if key == ("reward_terms", "sink_rate"):
            scale = ref["flight", "V"].abs()
        assert float(((a - b).abs() / scale).max()) < 1e-6, (k, key, a, b)


def _pare():
    from tensordict import TensorDict

    from harv_torchrl.controllers.pare import PareController

    ctrl = PareController()

    def act(obs: np.ndarray, k: int) -> np.ndarray:
        td = TensorDict(observation=torch.as_tensor(obs, dtype=torch.float64).reshape(1, -1))
        return ctrl(td)["action"][0].numpy().astype(np.float32)

    return act


@pytest.mark.parametrize(
    ("seconds", "two_phase"),
    [
        # the default run's reward: the tracking terms and bonuses gated by the latch (beyond
        # the paper), so the first latched step must pay the same on both paths; the other
        # tests here pay them ungated
        (24, {"tracking_after_recovery": True}),  # with an entry-measured altitude cost too
        pytest.param(60, {}, marks=pytest.mark.slow),
    ],
    ids=["24s-tracking_after_recovery", "60s"],
)
def test_a_closed_loop_flight_equals_the_batched_env_to_1e6(spin_env_factory, seconds, two_phase):
    # the seed spin's handover (the suite's small bank), the training task's period; the
    # default suite flies 24 s (PARE enters the condition at 16.8 s, latches 2 s later, and
    # flies 5 s latched), the opt-in one the task's 60
    handover = spin_env_factory(1, seed=0).reset()
    x0 = handover["plant_state"].double()
    entry = {"weight": 300.0, "scale_ft": 300.0, "measured_to": "entry"} if two_phase else None
    twin, ref = _pair(
        REWARD | {"two_phase": two_phase, "altitude_relative": entry},
        reset_mode="states",
        initial_states=x0,
        initial_surfaces=handover["surfaces"].double(),
        control_period=0.1,
        max_seconds=float(seconds),
        target_alpha=0.3,
        ground="truncate_recovered",
    )
    info, steps, worst = _fly(twin, ref, _pare(), 10 * seconds)
    assert steps == 10 * seconds  # the whole flight, truncated at its end
    assert info["recovered"] and 5 < info["time_to_recover"] < seconds - 6  # latched 4 s+
    assert info["altitude_lost"] > 1_000  # a spin recovery, not a benign flight
    assert worst < 1e-6


def test_a_failing_flight_equals_the_batched_env():
    # 40 ft above the ground, diving: the ground ends it (a failure before recovery)
    upsets = at_state(V=400.0, alpha=5 * DEG, gamma=-30 * DEG, h=40.0)
    twin, ref = _pair(reset_mode="upset", upsets=upsets, control_period=0.1)
    info, steps, _ = _fly(twin, ref, lambda obs, k: np.zeros(3, np.float32), 50)
    assert steps < 50 and info["termination_reason"] == "ground"


@pytest.mark.parametrize(
    "options",
    [
        dict(actuator="rate_limited", throttle=True, action_delay=1),
        dict(obs_noise=1.0, param_spread={"coef": 0.2, "mass": 0.1, "inertia": 0.1}),
    ],
    ids=["rate-limited-throttle-delay", "noise-airframes"],
)
def test_every_step_option_equals_the_batched_env(options):
    rng = np.random.default_rng(0)
    twin, ref = _pair(reset_mode="upset", control_period=0.05, **options)
    n_act = twin.action_space.shape[0]
    acts = rng.uniform(twin.action_space.low, twin.action_space.high, (25, n_act))
    _, steps, _ = _fly(twin, ref, lambda obs, k: acts[k].astype(np.float32), 25)
    assert steps >= 5


def test_a_reward_term_with_only_part_runs_the_twin_on_the_torchrl_env():
    from harv_torchrl.transforms import RewardTerm

    class Mine(RewardTerm):
        part_name = "mine"

        def __init__(self):
            super().__init__([("reward_terms", "rate_sq")])

        def part(self, tensordict, next_tensordict):
            return -next_tensordict.get(("reward_terms", "rate_sq"))

    kw = dict(reset_mode="upset", control_period=0.1)
    twin = HarvSpinGymEnv(transforms=[Mine()], **kw)
    assert not twin.fast
    twin.reset(seed=0)
    _, reward, *_, info = twin.step(np.zeros(3, np.float32))
    assert reward == info["reward/mine"] < 0
    with pytest.raises(ValueError, match="Mine defines part, not reward"):
        HarvSpinGymEnv(transforms=[Mine()], fast=True, **kw)
    assert HarvSpinGymEnv(**kw).fast  # the built-in terms all define reward(xp, ...)
