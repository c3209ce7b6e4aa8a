# PPO (TorchRL Collector + GAE + ClipPPOLoss). lr and gamma are the paper's.
lr: 3.0e-4                    # the paper's 5e-5 is algo=ppo_paper
lr_schedule: linear          # constant | linear (to zero at total_frames)
gamma: 0.995                  # 20 s horizon at 0.1 s control steps (paper: 0.99 at 0.01 s)
gae_lambda: 0.95
clip_epsilon: 0.2
epochs: 5
minibatch_size: 4096
entropy_coeff: 0.001
critic_coeff: 0.5
loss_critic_type: smooth_l1
max_grad_norm: 0.5
frames_per_batch: 32768      # a multiple of env.num_envs (32 steps of 1024 aircraft)
total_frames: 10000000
critic_input: privileged      # observation | privileged: the critic also sees altitude and the
                              # recovered latch (which decide ground failures); the policy never
teacher: null                 # a warm start from a controller (algo=ppo_teacher): DAgger, then PPO
critic_warmup_iters: 0        # PPO iterations that fit only the critic after a teacher warm start
