# The paper's reward structure, two-phase + potential-based shaping (gamma tied to algo.gamma),
# with tuned tracking weights; reward=paper has the paper's weights exactly.
name: pbrs
two_phase: {w_p1: 0.3, w_p21: 0.3, w_p22: 0.05, threshold: 0.17, indicator: rate_norm,
            bonus_tol: 0.017, bonus_alpha: 5.0, bonus_beta: 3.0, bonus_mu: 3.0, w_action: 1.0,
            w_alpha: 30.0, w_beta: 10.0, w_mu: 3.0}
# w_alpha, w_beta, w_mu: phase-2 quadratic tracking weights (paper: 1, 0, 0). At the paper's
# weights the policy ignored alpha_d (it flew alpha 0.12-0.16 rad for every alpha_d in 0-0.6);
# at w_alpha 10 it followed alpha_d but biased toward mid-range; 30 settles it (README).
# scale, w_beta, w_mu: the paper has 1, 0, 0 (potential-based, so the optimal policy is unchanged)
shaping: {w_p21: 0.3, terminal_potential: zero, scale: 10.0, w_beta: 1.0, w_mu: 1.0}
# altitude: AltitudePenalty before the recovered latch (not in the paper, whose reward never sees
# altitude); null turns it off. With scale_ft = c (the default, 300 ft) the cost is relative:
# weight * log(1 + altitude lost / c) per recovery, so 10 % more altitude costs about as much in
# a 600-ft departure as in a 4,000-ft spin. scale_ft: null gives the linear cost,
# -weight * max(sink rate ft/s, 0) per step (the previous default, weight 0.02). README "What
# mattered" has both.
altitude: {weight: 300.0, until_recovered: true, scale_ft: 300.0}
# altitude_relative: a second, relative AltitudePenalty beside the first (scale_ft required);
# null turns it off
altitude_relative: null
# action_rate: ActionRatePenalty, -weight * sum_i ((a_i - a_prev_i) / u_max_i)^2 (the paper's
# proposed fix for chattering; reward=pbrs_smooth sets weight 1.0). A run with weight 0.1
# collapsed after the warm start; 0.01 trains (README "What mattered"); null turns it off
action_rate: {weight: 0.01}
