# Two-phase reward without shaping.
defaults:
  - pbrs
  - _self_
name: two_phase
shaping: null
# without the shaping, the latch gate of pbrs would leave nothing before the latch that pays
# for flying into the recovered condition: phase 2 tracks from the phase switch on
two_phase: {tracking_after_recovery: false}
