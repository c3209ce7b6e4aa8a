# pbrs + the action-rate penalty the paper proposes against chattering.
defaults:
  - pbrs
  - _self_
name: pbrs_smooth
action_rate: {weight: 1.0}
