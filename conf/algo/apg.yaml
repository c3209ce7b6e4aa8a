# Analytic policy gradients through the differentiable env, SHAC-style (harv_torchrl.training.apg;
# docs/training.md, "Analytic policy gradients"). Inherits gamma, lr schedule, max_grad_norm, total_frames
# and critic_input from ppo.yaml; the PPO-only keys there (clip, epochs, minibatches,
# frames_per_batch) are unused: an iteration is one window of apg.horizon steps of every aircraft.
defaults:
  - ppo
  - _self_
name: apg
lr: 1.0e-3                    # actor (Adam)
total_frames: 2000000
apg:
  horizon: 16                 # control steps differentiated per window (1.6 s at 0.1 s)
  critic_lr: 1.0e-3
  critic_epochs: 4            # full-batch critic fits to TD(lambda) targets per window
  lmbda: 0.95
  norm_warmup_steps: 40       # no-gradient steps that set the observation norm, then frozen
