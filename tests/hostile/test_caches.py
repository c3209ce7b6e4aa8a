"""Family B (caches): a cached bank that is corrupt, a foreign pickle, of the wrong shape or
dtype, non-finite or of another plant is recomputed with one warning line; a bad bound file is
ignored with one warning line naming it. Nothing in a cached file runs."""

from __future__ import annotations

import dataclasses
import pickle

import pytest
import torch

import harv_torchrl.envs.departures as D
import harv_torchrl.envs.initial_conditions as IC
from harv_torchrl.evaluation.bounds import bound_key, bound_path, load_bound

from ._harness import one_warning

#: A spin bank that integrates in milliseconds: 3 rows, a 0.05 s hold.
SPIN = dict(hold=0.05, seed=7)
#: A departure bank as cheap: short holds, every candidate kept.
TINY_DEP = dataclasses.replace(
    D.DepartureDistribution(),
    hold=(0.05, 0.1),
    post_stall_alpha_deg=0.0,
    post_stall_rate=0.0,
    min_handover_altitude=0.0,
)


class _Evil:
    def __reduce__(self):
        import os

        return (os.system, ("echo pwned > PWNED",))


def _bad_files(good):
    """(name, writer) of each hostile replacement of a cached record ``good``."""
    states = good["states"]
    return [
        ("garbage", lambda p: p.write_bytes(b"not a torch file")),
        ("truncated", lambda p: p.write_bytes(p.read_bytes()[:40])),
        ("code", lambda p: p.write_bytes(pickle.dumps(_Evil()))),
        ("nan", lambda p: torch.save(good | {"states": states * float("nan")}, p)),
        ("shape", lambda p: torch.save(good | {"states": states[:, :5]}, p)),
        ("dtype", lambda p: torch.save(good | {"states": states.float()}, p)),
        ("plant", lambda p: torch.save(good | {"fingerprint": "0" * 16}, p)),
        ("list", lambda p: torch.save([1, 2, 3], p)),
    ]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HARV_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    IC._spin_bank_cpu.cache_clear()
    D._bank_cpu.cache_clear()
    yield tmp_path / "cache"
    IC._spin_bank_cpu.cache_clear()
    D._bank_cpu.cache_clear()


def test_a_bad_cached_spin_bank_is_recomputed_with_one_warning(cache, capsys):
    ref = IC.spin_bank(3, dtype=torch.float64, **SPIN)
    (path,) = cache.glob("spin_bank_*.pt")
    good = torch.load(path, weights_only=True)
    assert good["format"] == IC.SPIN_BANK_FORMAT and good["fingerprint"] in path.name
    capsys.readouterr()
    for name, write in _bad_files(good):
        write(path)
        IC._spin_bank_cpu.cache_clear()
        again = IC.spin_bank(3, dtype=torch.float64, **SPIN)
        assert torch.equal(again, ref), name
        one_warning(capsys.readouterr().err, "spin bank", str(path), "recomputing")
        assert torch.load(path, weights_only=True)["format"] == IC.SPIN_BANK_FORMAT, name
    assert not (cache.parent / "PWNED").exists()
    IC._spin_bank_cpu.cache_clear()
    IC.spin_bank(3, dtype=torch.float64, **SPIN)  # the rewritten file is read back silently
    assert capsys.readouterr().err == ""


def test_the_old_plain_spin_bank_file_is_still_read(cache, capsys):
    ref = IC.spin_bank(3, dtype=torch.float64, **SPIN)
    (path,) = cache.glob("spin_bank_*.pt")
    torch.save(ref.clone(), path)
    IC._spin_bank_cpu.cache_clear()
    capsys.readouterr()
    assert torch.equal(IC.spin_bank(3, dtype=torch.float64, **SPIN), ref)
    assert capsys.readouterr().err == ""


def test_a_bad_cached_departure_bank_is_recomputed_with_one_warning(cache, capsys):
    ref_x, ref_u = D.departure_bank(4, TINY_DEP, seed=5, dtype=torch.float64)
    (path,) = cache.glob("departure_bank_*.pt")
    good = torch.load(path, weights_only=True)
    cases = [
        *_bad_files(good),
        ("controls", lambda p: torch.save(good | {"controls": good["controls"][:2]}, p)),
        ("acceptance", lambda p: torch.save(good | {"acceptance": float("nan")}, p)),
    ]
    capsys.readouterr()
    for name, write in cases:
        write(path)
        D._bank_cpu.cache_clear()
        x, u = D.departure_bank(4, TINY_DEP, seed=5, dtype=torch.float64)
        assert torch.equal(x, ref_x) and torch.equal(u, ref_u), name
        one_warning(capsys.readouterr().err, "departure bank", str(path), "recomputing")
    assert not (cache.parent / "PWNED").exists()


def _bound(states):
    n = states.shape[0]
    return {
        "key": bound_key(states),
        "states": states.clone(),
        "altitude_lost_ft": torch.full((n,), 1_000.0, dtype=torch.float64),
        "time_to_recover_s": torch.full((n,), 10.0, dtype=torch.float64),
        "recovered": torch.ones(n, dtype=torch.bool),
    }


def test_a_bad_bound_file_is_ignored_with_one_warning_naming_it(cache, capsys):
    states = torch.zeros(2, 13, dtype=torch.float64)
    path = bound_path(states)
    path.parent.mkdir(parents=True)
    good = _bound(states)
    torch.save(good, path)
    assert load_bound(states) is not None and capsys.readouterr().err == ""
    cases = [
        ("garbage", lambda p: p.write_bytes(b"\x80\x04garbage")),
        ("code", lambda p: p.write_bytes(pickle.dumps(_Evil()))),
        ("shape", lambda p: torch.save(good | {"altitude_lost_ft": torch.zeros(5)}, p)),
        ("dtype", lambda p: torch.save(good | {"time_to_recover_s": torch.zeros(2).long()}, p)),
        ("missing", lambda p: torch.save({"key": good["key"]}, p)),
        ("list", lambda p: torch.save([good], p)),
    ]
    for name, write in cases:
        write(path)
        assert load_bound(states) is None, name
        one_warning(capsys.readouterr().err, "ignoring the bound file", str(path))
    assert not (cache.parent / "PWNED").exists()
