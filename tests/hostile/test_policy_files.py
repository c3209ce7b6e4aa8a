"""Family B (policies): a policy file is checked structurally before any network is built;
every bad one is one ``CheckpointError`` line naming the file, and ``harv evaluate
--controllers rl=FILE`` turns it into exit code 2."""

from __future__ import annotations

import pytest
import torch

from harv_torchrl.policies.checkpoint import CheckpointError
from harv_torchrl.policies.policy_io import MAX_LAYERS, MAX_WIDTH, load_policy

from ._harness import harv_refuses


@pytest.fixture
def policy(tiny_policy_dir):
    path = tiny_policy_dir / "policy.pt"
    return path, torch.load(path, weights_only=True)


def _first_weight(obj) -> str:
    return next(k for k, v in obj["actor"].items() if v.dim() == 2)


CASES = {
    "no_net_cfg": (lambda o: o.pop("net_cfg"), "lacks net_cfg"),
    "no_actor": (lambda o: o.pop("actor"), "lacks actor"),
    "huge": (
        lambda o: o["net_cfg"].update(hidden=[40_000, 40_000]),
        f"net_cfg.hidden=[40000, 40000] is not a list of 1 to {MAX_LAYERS} layer widths",
    ),
    "deep": (lambda o: o["net_cfg"].update(hidden=[8] * 9), "layer widths"),
    "string_width": (lambda o: o["net_cfg"].update(hidden=["8", 8]), "layer widths"),
    "net_cfg_list": (lambda o: o.update(net_cfg=[8, 8]), "net_cfg is a list"),
    "recurrent_huge": (
        lambda o: o["net_cfg"].update(recurrent="gru", recurrent_size=10**6),
        "net_cfg.recurrent_size=1000000",
    ),
    "obs_loc_size": (lambda o: o.update(obs_loc=torch.zeros(5)), "obs_loc has shape (5,)"),
    "obs_scale_zero": (lambda o: o.update(obs_scale=torch.zeros(11)), "obs_scale has entries"),
    "obs_loc_nan": (
        lambda o: o.update(obs_loc=torch.full((11,), float("nan"))),
        "obs_loc is not finite",
    ),
    "weight_shape": (
        lambda o: o["actor"].update({_first_weight(o): torch.zeros(3, 3)}),
        "has shape (3, 3), its net_cfg needs",
    ),
    "weight_nan": (
        lambda o: o["actor"][_first_weight(o)].fill_(float("nan")),
        "holds non-finite values",
    ),
    "extra_weight": (
        lambda o: o["actor"].update({"bogus.weight": torch.zeros(2)}),
        "unexpected ['bogus.weight']",
    ),
    "frames": (lambda o: o.update(frames=-4), "frames=-4"),
    "activation": (lambda o: o["net_cfg"].update(activation="evil"), "bad net config"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_policy_file_is_one_error_naming_it(case, policy):
    path, obj = policy
    edit, needle = CASES[case]
    edit(obj)
    torch.save(obj, path)
    with pytest.raises(CheckpointError) as err:
        load_policy(path)
    msg = str(err.value)
    assert needle in msg and repr(str(path)) in msg and "\n" not in msg


def test_the_cap_is_documented_and_the_tiny_policy_loads(policy):
    path, _ = policy
    assert (MAX_WIDTH, MAX_LAYERS) == (4_096, 8)
    load_policy(path)


def test_harv_evaluate_refuses_a_policy_without_net_cfg_in_one_line(policy, tmp_path, capsys):
    path, obj = policy
    del obj["net_cfg"]
    torch.save(obj, path)
    harv_refuses(
        ["evaluate", "--controllers", f"rl={path}", "--out", str(tmp_path / "r"), "--no-progress"],
        capsys,
        "lacks net_cfg",
        str(path),
    )
    assert not (tmp_path / "r" / "index.md").exists()
