# PPO warm-started by DAgger from the sliding-mode controller (harv_torchrl.training.teacher):
# `iterations` rounds of `steps` control periods of every training aircraft, teacher share beta
# from 1 down to beta_end, the actor's mean fit to the teacher's actions on everything visited.
defaults:
  - ppo
  - _self_
teacher:
  name: smc                   # smc | pare
  iterations: 8
  steps: 64                   # control periods per round (x env.num_envs aircraft)
  epochs: 4                   # passes over the aggregated data per round
  minibatch_size: 4096
  lr: 1.0e-3
  beta_end: 0.0
  init_std: 0.2               # the actor's exploration std (pre-tanh) after the warm start
  max_samples: 1000000        # most recent labelled states kept
critic_warmup_iters: 5
