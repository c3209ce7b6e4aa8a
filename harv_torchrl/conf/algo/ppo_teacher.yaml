# PPO warm-started by DAgger from the sliding-mode controller (the teacher block is in ppo.yaml).
defaults:
  - ppo
  - _self_
teacher:
  name: smc
