"""One controller interface: the same TensorDict module flies the plant-rate simulator
(:func:`harv_torchrl.scenario.simulate`) and the env, and both give it the same inputs, so a
controller commanding at every 0.01 s step flies the same trajectory in either."""

from __future__ import annotations

import torch

from harv_torchrl.controllers import make_controller
from harv_torchrl.dynamics import flight_outputs
from harv_torchrl.dynamics.state import OUTPUTS
from harv_torchrl.envs import HarvSpinEnv
from harv_torchrl.envs.initial_conditions import spin_bank
from harv_torchrl.envs.seed import EVAL_TARGET_ALPHA, PRO_SPIN_SURFACES
from harv_torchrl.scenario import fixed, simulate


def test_the_smc_flies_the_same_spin_recovery_in_the_simulator_and_in_the_env():
    x0 = spin_bank(3, seed=7, hold=2.0).double()  # noisy s0, 2 s pro-spin: three different spins
    steps = 30  # 0.3 s at 0.01 s (the float64 SMC costs ~60 ms a step)
    smc = make_controller("smc")
    traj = simulate(x0, smc, steps * 0.01, target=(EVAL_TARGET_ALPHA, 0.0, 0.0))
    env = HarvSpinEnv(
        num_envs=3,
        reset_mode="states",
        initial_states=x0,
        initial_surfaces=torch.tensor(PRO_SPIN_SURFACES, dtype=torch.float64).expand(3, 3).clone(),
        control_period=0.01,
        target_alpha=EVAL_TARGET_ALPHA,
        max_seconds=10.0,
        dtype=torch.float64,
        seed=0,
    )
    td = env.rollout(steps, policy=make_controller("smc"), break_when_any_done=False)
    env_y = flight_outputs(td["next", "plant_state"]).transpose(0, 1)  # (T, 3, 13)
    sim_y = traj.outputs[1:]  # sample 0 is x0
    assert sim_y.shape == env_y.shape == (steps, 3, 13)
    torch.testing.assert_close(sim_y, env_y, rtol=1e-9, atol=1e-9)
    # the flight is not trivial: the SMC left the pro-spin surfaces and flew elsewhere
    pro = torch.tensor(PRO_SPIN_SURFACES, dtype=torch.float64)
    assert ((td["next", "applied_action"] - pro).abs().amax(-1) > 0.1).all()
    held = simulate(x0, fixed(PRO_SPIN_SURFACES), steps * 0.01).outputs[-1]
    assert ((held - sim_y[-1]).abs().amax(-1) > 1e-3).all()


def test_one_aircraft_flies_the_fast_path_and_the_same_trajectory_as_in_a_batch():
    # the simulator is the one flight loop: one aircraft on the single-aircraft fast path
    # (float64 scalar plant), a batch through env.step; both start from the same spin
    x0 = spin_bank(2, seed=7, hold=2.0).double()
    pare = make_controller("pare")
    one = simulate(x0[0], pare, 1.0, hold=0.2)
    both = simulate(x0, pare, 1.0, hold=0.2)
    assert one.outputs.shape == (121, 13) and both.outputs.shape == (121, 2, 13)
    # mu and chi are singular in the vertical dive the spin passes (gamma = -90 deg), where the
    # two plants' last-bit differences become 1e-7 rad; the rest agrees to 1e-9
    wind = [i for i, k in enumerate(OUTPUTS) if k in ("mu", "chi")]
    rest = [i for i in range(len(OUTPUTS)) if i not in wind]
    torch.testing.assert_close(one.outputs[:, rest], both.outputs[:, 0, rest], rtol=1e-9, atol=1e-9)
    torch.testing.assert_close(one.outputs[:, wind], both.outputs[:, 0, wind], rtol=0, atol=1e-6)
    torch.testing.assert_close(one.controls, both.controls[:, 0], rtol=1e-9, atol=1e-9)
    # the hold flew pro-spin, PARE then commanded something else
    pro = torch.tensor(PRO_SPIN_SURFACES, dtype=torch.float64)
    assert torch.equal(one.controls[0, :3], pro) and (one.controls[-1, :3] - pro).abs().max() > 0.1
