"""The best-known recovery of each aircraft (:func:`best_known`), which ``harv optimal`` writes as
a bound file (:mod:`.bounds`).

For every aircraft the controllers named as warm starts (default SMC and PARE; add the RL policy
for a tighter bound) fly first, in the evaluation's env. Their applied surface histories, resampled
to the optimiser's knots and time-compressed onto earlier recovery knots (``fractions`` of their
own recovery time), plus perturbed restarts, are the rows of one batch that
:func:`harv_torchrl.analysis.optimal.optimise` improves. Every row's best iterate is then flown
open loop in the same env as the controllers (float32, 0.01 s RK4, the same metrics), and only
that re-flight counts. Per aircraft the best verified loss, or the best warm start's own flight
when no optimised row beats it, is the **best known** recovery: an upper bound on the optimum.
"""

from __future__ import annotations

import dataclasses
import math
import time

import torch

from ..analysis.optimal import OptimalConfig, compress, from_commands, make_step, optimise
from ..controllers import controller_names, make_controller
from ..dynamics import default_params
from ..envs.terms import RecoveryCriteria
from ..scenario import Trajectory
from .bounds import bound_key
from .open_loop import OpenLoop, knot_commands
from .scenarios import EVAL_TARGET_ALPHA, Aircraft, control_period_of
from .simulate import simulate

#: Default recovery-time fractions of each warm start tried.
FRACTIONS: tuple[float, ...] = (0.55, 0.7, 0.85, 1.0)


def check_warm_starts(warm: list[str], fractions: tuple[float, ...], restarts: int) -> None:
    """Fail before any flight on no warm start, a fraction outside (0, 1], fewer than one
    restart, or a controller name or path that does not build."""
    if not warm:
        raise ValueError("at least one warm-start controller is needed, e.g. smc")
    bad = [f for f in fractions if not 0 < f <= 1]
    if not fractions or bad:
        raise ValueError(f"fractions must be in (0, 1], got {list(fractions)}")
    if restarts < 1:
        raise ValueError(f"restarts must be >= 1, got {restarts}")
    for spec in warm:
        make_controller(spec)  # a bad name or path fails here, before any flight


def best_known(
    aircraft: Aircraft,
    warm: list[str],
    cfg: OptimalConfig | None = None,
    *,
    fractions: tuple[float, ...] = FRACTIONS,
    restarts: int = 1,
    seconds: float = 90.0,
    chunk: int = 256,
    verify_every: int = 100,
    compile: bool = True,
    seed: int = 0,
    log=print,
) -> tuple[dict, dict[str, Trajectory]]:
    """Bound every aircraft (see the module docstring). Returns the bound, a dict of ``(n,)``
    tensors ``altitude_lost_ft``, ``time_to_recover_s``, ``recovered``, the per-aircraft
    ``source`` names, the best ``commands`` ``(n, T, 3)`` (the optimised history, or a warm
    start's applied surfaces averaged over each knot where its own flight is the best known;
    zero where none recovered), each warm start's own metrics, the ``convergence`` (per
    aircraft, the verified bound had the optimiser stopped at each ``iteration``, every
    ``verify_every`` and the last, 0 being the best warm start's own flight:
    ``altitude_lost_ft`` ``(marks, n)``) and the run's settings (tensors and plain types only,
    so ``torch.load(weights_only=True)`` reads it); and the first aircraft's warm-start flights
    as :class:`Trajectory` objects, for its figure."""
    cfg = OptimalConfig() if cfg is None else cfg
    check_warm_starts(warm, fractions, restarts)
    if verify_every < 1:
        raise ValueError(f"verify_every must be >= 1 iteration, got {verify_every}")
    t0 = time.perf_counter()
    n = aircraft.states.shape[0]
    crit = RecoveryCriteria()
    hold = round(crit.hold_s / cfg.period)
    total = round(seconds / cfg.period)

    # 1. Warm starts: every controller in the evaluation env; its knot commands and metrics.
    warm_cmds, warm_metrics, first = {}, {}, {}
    for spec, name in controller_names(list(warm)).items():
        ctrl = make_controller(spec)
        env = aircraft.env(seconds=seconds, period=control_period_of(ctrl))
        rec = simulate(env, ctrl, stop_when_settled=False)
        m = rec.metrics()
        warm_metrics[name] = {
            k: m[k].cpu() for k in ("recovered", "altitude_lost_ft", "time_to_recover_s")
        }
        warm_cmds[name] = knot_commands(rec, cfg.period, total)
        first[name] = rec.trajectory(0)
        log(f"warm start {name}: {int(m['recovered'].sum())}/{n} recovered")

    # 2. Rows: (aircraft, warm start, fraction, restart), each with its recovery knot.
    gen = torch.Generator().manual_seed(seed)
    rows_i, rows_K, rows_z, rows_src, rows_f = [], [], [], [], []
    for name, cmds in warm_cmds.items():
        wm = warm_metrics[name]
        for i in range(n):
            if not bool(wm["recovered"][i]):
                continue
            kc = max(round(float(wm["time_to_recover_s"][i]) / cfg.period), 1)
            for f in fractions:
                K = max(round(f * kc), 1)
                guess = compress(cmds[i], kc, K, K + hold + 1)
                for r in range(restarts):
                    z = from_commands(guess)
                    if r:
                        z = z + 0.3 * torch.randn(z.shape, generator=gen, dtype=z.dtype)
                    rows_i.append(i), rows_K.append(K), rows_z.append(z), rows_src.append(name)
                    rows_f.append(f)
    lost = torch.full((n,), math.nan, dtype=torch.float64)
    t_rec = torch.full((n,), math.nan, dtype=torch.float64)
    source = ["-"] * n
    best_cmd = torch.zeros(n, total, 3, dtype=torch.float64)
    # The warm starts' own flights are known recoveries: the bound starts there (with their
    # applied surfaces at the knots as the commands).
    for name, wm in warm_metrics.items():
        a = wm["altitude_lost_ft"].double()
        better = wm["recovered"] & ~(a >= lost)  # NaN-safe: not yet bounded, or lower
        lost, t_rec = (
            torch.where(better, a, lost),
            torch.where(better, wm["time_to_recover_s"].double(), t_rec),
        )
        for i in better.nonzero().flatten().tolist():
            source[i] = name
            best_cmd[i] = warm_cmds[name][i]
    log(
        f"{len(rows_i)} rows to optimise ({len(warm_cmds)} warm starts x {len(fractions)} "
        f"fractions x {restarts} restarts per recovered aircraft)"
    )

    # 3. Optimise in chunks of rows sorted by recovery knot (so little of a chunk is padding),
    # each padded to one shape so its compiled step is built once. Every ``verify_every``
    # iterations each row's would-be result is kept, to be re-flown: the bound's convergence.
    order = sorted(range(len(rows_i)), key=lambda j: (rows_K[j], j))
    rows_i, rows_K, rows_z, rows_src, rows_f = (
        [rows[j] for j in order] for rows in (rows_i, rows_K, rows_z, rows_src, rows_f)
    )
    marks = [*range(verify_every, cfg.iterations, verify_every), cfg.iterations]
    params = default_params(dtype=torch.float64)
    step = make_step(params, cfg.period, cfg.substeps, compile=compile)
    x_all = aircraft.states.double()
    target_row = torch.tensor([EVAL_TARGET_ALPHA, 0.0, 0.0], dtype=torch.float64)
    snaps: list[list[torch.Tensor]] = [[] for _ in marks]
    model_lost, final_K = [], []
    B = len(rows_i)
    width = chunk if B > chunk else B
    for c0 in range(0, B, max(width, 1)):
        idx = list(range(c0, min(c0 + width, B)))
        pad = idx + [idx[-1]] * (width - len(idx))
        T = max(rows_K[j] for j in pad) + hold + 1
        z0 = torch.stack(
            [
                torch.cat((rows_z[j], rows_z[j][-1:].expand(T - rows_z[j].shape[0], 3)))[:T]
                for j in pad
            ]
        )
        K = torch.tensor([rows_K[j] for j in pad])
        x0 = x_all[[rows_i[j] for j in pad]]

        def report(it, loss, met, best, idx=idx):
            if it % 25 == 0 or it == cfg.iterations:
                n_ok = int(met[: len(idx)].sum())
                b = best[: len(idx)]
                low = (
                    f", lowest {float(b[torch.isfinite(b)].min()):,.0f} ft"
                    if torch.isfinite(b).any()
                    else ""
                )
                log(
                    f"  iteration {it}: {n_ok}/{len(idx)} rows meet the condition{low} "
                    f"({time.perf_counter() - t0:.0f} s)"
                )

        res = optimise(
            x0,
            target_row.expand(len(pad), 3),
            z0,
            K,
            cfg,
            params=params,
            step=step,
            callback=report,
            snapshot_at=tuple(marks),
        )
        for m, snap in enumerate(res.snapshots):  # the last is res.commands
            snaps[m].extend(snap[: len(idx)])
        model_lost.extend(float(v) for v in res.altitude_lost_ft[: len(idx)])
        final_K.extend(int(v) for v in res.knot[: len(idx)])
        log(
            f"rows {c0 + 1}-{c0 + len(idx)}: met in the model "
            f"{int(res.recovered[: len(idx)].sum())}/{len(idx)}, "
            f"{time.perf_counter() - t0:.0f} s"
        )

    # 4. Re-fly every row open loop in the evaluation env, at every mark; only that counts. Per
    # aircraft the bound after a mark is the lowest verified loss so far (warm starts included).
    rows_out: list[dict] = []
    warm_lost = lost.clone()
    converge = lost.expand(len(marks), n).clone()
    for m, rows_cmd in enumerate(snaps if B else []):
        Tmax = max(c.shape[0] for c in rows_cmd)
        cmds = torch.stack([torch.cat((c, c[-1:].expand(Tmax - c.shape[0], 3))) for c in rows_cmd])
        env = aircraft.env(
            torch.tensor(rows_i), seconds=min(seconds, Tmax * cfg.period + 5.0), period=cfg.period
        )
        rec = simulate(env, OpenLoop(cmds, cfg.period))
        metrics = rec.metrics()
        verified = metrics["recovered"].cpu()
        for j in range(B):
            i = rows_i[j]
            a = float(metrics["altitude_lost_ft"][j])
            if bool(verified[j]) and not a >= float(lost[i]):
                lost[i], t_rec[i] = a, float(metrics["time_to_recover_s"][j])
                source[i] = f"optimiser ({rows_src[j]} warm start)"
                if best_cmd.shape[1] < Tmax:
                    best_cmd = torch.cat(
                        (best_cmd, best_cmd[:, -1:].expand(-1, Tmax - best_cmd.shape[1], -1)), 1
                    )
                best_cmd[i, :Tmax] = cmds[j]
                best_cmd[i, Tmax:] = cmds[j, -1]
        converge[m] = lost
        log(
            f"re-flown at iteration {marks[m]}: {int(verified.sum())}/{B} rows recovered in the "
            f"env; median best known {float(lost.nanmedian()):,.0f} ft "
            f"({time.perf_counter() - t0:.0f} s)"
        )
    if B:
        rows_out = [
            {
                "aircraft": rows_i[j],
                "warm_start": rows_src[j],
                "fraction": rows_f[j],
                "start_knot": rows_K[j],
                "knot": final_K[j],
                "model_altitude_lost_ft": model_lost[j],
                "altitude_lost_ft": float(metrics["altitude_lost_ft"][j]),
                "time_to_recover_s": float(metrics["time_to_recover_s"][j]),
            }
            for j in range(B)
        ]
    return {
        "key": bound_key(aircraft.states),
        "scenario": aircraft.name,
        "states": aircraft.states.clone(),
        "altitude_lost_ft": lost,
        "time_to_recover_s": t_rec,
        "recovered": torch.isfinite(lost),
        "source": source,
        "commands": best_cmd,
        "warm_starts": warm_metrics,
        "rows": rows_out,
        "convergence": {
            "iteration": torch.tensor([0, *marks]),
            "altitude_lost_ft": torch.cat((warm_lost[None], converge)),
        },
        "settings": {
            "config": dataclasses.asdict(cfg),
            "fractions": list(fractions),
            "restarts": restarts,
            "warm": list(warm),
            "seconds": seconds,
            "verify_every": verify_every,
            "rows": B,
            "wall_s": time.perf_counter() - t0,
        },
    }, first


__all__ = ["FRACTIONS", "best_known", "check_warm_starts"]
