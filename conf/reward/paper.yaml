# The paper's reward exactly as printed (section IV-A): pbrs with its weights, unit-scale
# potential of -e_a^2 - w_p21 |w|^2 only, no quadratic sideslip or bank terms.
defaults:
  - pbrs
  - _self_
two_phase: {w_alpha: 1.0, w_beta: 0.0, w_mu: 0.0, tracking_after_recovery: false}
shaping: {scale: 1.0, w_beta: 0.0, w_mu: 0.0}
altitude: null
action_rate: null
