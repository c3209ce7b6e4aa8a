# The paper's reward structure, two-phase + potential-based shaping (gamma tied to algo.gamma),
# with tuned tracking weights; reward=paper has the paper's weights exactly.
#
# Every entry but `name` is one reward transform, built by Hydra from its `_target_` (a
# TorchRL Transform; the discount algo.gamma goes to any that takes a `gamma`) and applied in
# this order; null turns an entry off. A new term is one class and one entry, e.g.
#   python train.py +reward.my_term='{_target_: mypkg.MyTerm, weight: 0.1}'
# (subclass harv_torchrl.transforms.RewardTerm and define `part`; docs/plant.md, "Reward terms").
name: pbrs
two_phase: {_target_: harv_torchrl.transforms.TwoPhaseReward, w_p1: 0.3, w_p21: 0.3, w_p22: 0.05,
            threshold: 0.17, indicator: rate_norm, bonus_tol: 0.017, bonus_alpha: 5.0, bonus_beta: 3.0, bonus_mu: 3.0, w_action: 1.0,
            w_alpha: 30.0, w_beta: 10.0, w_mu: 3.0, bonus_in_phase1: false, bonus_after_recovery: false,
            tracking_after_recovery: true}
# bonus_in_phase1: bonuses and action penalty in phase 1 too; bonus_after_recovery: the bonuses
# only once the recovered latch is set; tracking_after_recovery: the bonuses and phase 2's
# tracking terms only once it is set, so before the latch phase 2 pays only for the rates, the
# action penalty (w_action) and, beside it, the altitude and the shaping (all beyond the paper; the default since, over three seeds, it flew the held-out
# sets on average as well or slightly better, with less spread on departures and robust spins:
# docs/experiments.md, "The latch-gated default").
# w_alpha, w_beta, w_mu: phase-2 quadratic tracking weights (paper: 1, 0, 0). At the paper's
# weights the policy ignored alpha_d (it flew alpha 0.12-0.16 rad for every alpha_d in 0-0.6);
# at w_alpha 10 it followed alpha_d but biased toward mid-range; 30 settles it (docs/experiments.md).
# scale, w_beta, w_mu: the paper has 1, 0, 0 (potential-based, so the optimal policy is unchanged)
shaping: {_target_: harv_torchrl.transforms.PotentialShaping, w_p21: 0.3, terminal_potential: zero,
          scale: 10.0, w_beta: 1.0, w_mu: 1.0}
# action_rate: ActionRatePenalty, -weight * sum_i ((a_i - a_prev_i) / u_max_i)^2 (the paper's
# proposed fix for chattering; reward=pbrs_smooth sets weight 1.0). A run with weight 0.1
# collapsed after the warm start; 0.01 trains (docs/experiments.md, "What mattered"); null turns it off
action_rate: {_target_: harv_torchrl.transforms.ActionRatePenalty, weight: 0.01}
# altitude: AltitudePenalty before the recovered latch (not in the paper, whose reward never sees
# altitude); null turns it off. With scale_ft = c (the default, 300 ft) the cost is relative:
# weight * log(1 + altitude lost / c) per recovery, so 10 % more altitude costs about as much in
# a 600-ft departure as in a 4,000-ft spin. scale_ft: null gives the linear cost,
# -weight * max(sink rate ft/s, 0) per step (the previous default, weight 0.02). docs/experiments.md, "What
# mattered" has both.
# measured_to: where the relative cost stops measuring, null or latch (the recovered latch, 2 s
# into the held condition, so the hold's altitude is charged too) | entry (where the held
# condition began: the benchmark's altitude lost).
altitude: {_target_: harv_torchrl.transforms.AltitudePenalty, weight: 300.0, until_recovered: true,
           scale_ft: 300.0, measured_to: null}
# altitude_relative: a second, relative AltitudePenalty beside the first, e.g.
# {_target_: harv_torchrl.transforms.AltitudePenalty, name: altitude_relative, weight: 300,
#  scale_ft: 300}; null turns it off
altitude_relative: null
