# PPO (TorchRL Collector + GAE + ClipPPOLoss). lr and gamma are the paper's.
lr: 5.0e-5
lr_schedule: constant        # constant | linear
gamma: 0.99
gae_lambda: 0.95
clip_epsilon: 0.2
epochs: 10
minibatch_size: 1024
entropy_coeff: 0.0
critic_coeff: 0.5
loss_critic_type: smooth_l1
max_grad_norm: 0.5
frames_per_batch: 4096       # a multiple of env.num_envs
total_frames: 2000000
