"""Per-iteration training scalars from a collected batch: the episode and reward statistics
(``train/*``, ``reward/*``) and the critic's explained variance (``losses/explained_variance``)."""

from __future__ import annotations

from ..envs import Termination


def episode_stats(batch) -> dict[str, float]:
    """``reward/<term>`` and ``reward/part_<part>`` (per-step means), ``reward/total``, and, over
    the episodes that ended in ``batch``, ``train/{episode_return,episode_length,recovery_rate,
    failure_rate,episodes}``, ``train/ended_<reason>`` and (of the recovered ones)
    ``train/{altitude_lost_ft,time_to_recover_s}``."""
    nxt = batch["next"]
    done = nxt["done"].squeeze(-1)
    out: dict[str, float] = {}
    for k in nxt["reward_terms"].keys():
        out[f"reward/{k}"] = float(nxt["reward_terms", k].mean())
    if "reward_parts" in nxt.keys():
        for k in nxt["reward_parts"].keys():
            out[f"reward/part_{k}"] = float(nxt["reward_parts", k].mean())
    out["reward/total"] = float(nxt["reward"].mean())
    if done.any():
        rec = nxt["recovered"].squeeze(-1)[done]
        out["train/episode_return"] = float(nxt["episode_reward"].squeeze(-1)[done].mean())
        out["train/episode_length"] = float(nxt["step_count"].squeeze(-1)[done].float().mean())
        out["train/recovery_rate"] = float(rec.float().mean())
        out["train/failure_rate"] = float(nxt["terminated"].squeeze(-1)[done].float().mean())
        out["train/episodes"] = float(done.sum())
        reasons = nxt["termination_reason"].squeeze(-1)[done]
        for reason in Termination:
            if reason is not Termination.NONE:
                out[f"train/ended_{reason.name.lower()}"] = float(
                    (reasons == reason).float().mean()
                )
        if rec.any():
            out["train/altitude_lost_ft"] = float(
                nxt["altitude_lost"].squeeze(-1)[done][rec].mean()
            )
            out["train/time_to_recover_s"] = float(
                nxt["time_to_recover"].squeeze(-1)[done][rec].mean()
            )
    return out


def explained_variance(batch) -> float:
    """1 - Var(value_target - state_value) / Var(value_target); NaN for constant targets."""
    y, v = batch["value_target"], batch["state_value"]
    var = y.var()
    return float(1 - (y - v).var() / var) if var > 0 else float("nan")
