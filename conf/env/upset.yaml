# Random post-stall / spin upsets (UpsetDistribution defaults), plus the seed-spin evaluation.
defaults:
  - spin
  - _self_
name: upset
reset_mode: upset
