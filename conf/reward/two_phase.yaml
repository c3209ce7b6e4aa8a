# Two-phase reward without shaping.
defaults:
  - pbrs
  - _self_
name: two_phase
shaping: null
