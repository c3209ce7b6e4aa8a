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
# What PPO's ratio divides by: collected (the collector's log-probs; saturated samples' ratios
# start near 0, so those frames drop out) | rescored (the loss's own path; every ratio starts
# at 1) | drop_unscorable (rescored; frames the TanhNormal cannot score get no policy gradient).
behaviour_log_prob: collected
frames_per_batch: 32768      # a multiple of env.num_envs (32 steps of 1024 aircraft)
total_frames: 10000000
# Smoothness regularisers on the policy's mean action a(s) (CAPS, Mysore et al. 2021;
# harv_torchrl.training.smoothness), added to PPO's loss: temporal * ||a(s_t) - a(s_t+1)|| and
# spatial * ||a(s) - a(s + sigma eps)||, a in half-travel units, s normalised; warm_start: the
# spatial term in the DAgger imitation too. 0 turns a term off (MLP policies only).
smoothness:
  temporal: 0.0
  spatial: 0.0
  sigma: 0.05
  warm_start: false
critic_input: privileged      # observation | privileged: the critic also sees altitude and the
                              # recovered latch (which decide ground failures); the policy never
# A warm start from a controller before PPO (DAgger, harv_torchrl.training.teacher): `iterations`
# rounds of `steps` control periods of every training aircraft, the teacher's share beta from 1
# down to beta_end, the actor's mean fit to the teacher's actions on everything visited.
teacher:
  name: null                  # smc | pare | pare_smc | null (pure PPO); algo=ppo_teacher: pare_smc
  iterations: 8
  steps: 64                   # control periods per round (x env.num_envs aircraft)
  epochs: 4                   # passes over the aggregated data per round
  minibatch_size: 4096
  lr: 1.0e-3
  beta_end: 0.0
  init_std: 0.2               # the actor's exploration std (pre-tanh) after the warm start
  max_samples: 1000000        # most recent labelled states kept
  options: null               # the teacher's constructor keywords, e.g. {pare: {k_ail: 3}} for pare_smc
# The optimiser as a teacher (harv_torchrl.training.demos, docs/training.md): the best-known
# recoveries (harv optimal) of n draws of the training env, computed once and cached under
# $HARV_CACHE_DIR/demos, imitated at weight * decay**iteration beside PPO's loss (and in the
# warm start with warm_start). Training draws only (a seed of their own), never held-out ones.
demos:
  n: 0                        # training aircraft bounded (0: off)
  seed: 0                     # the draw's seed (shared by every run seed, so cached once)
  warm: smc                   # the optimiser's warm starts (harv optimal --warm), comma-separated
  iterations: 150             # optimiser iterations per aircraft
  seconds: 90.0               # warm-start flight time
  tail_s: 5.0                 # seconds after the recovery that are imitated too
  weight: 1.0
  decay: 1.0                  # per PPO iteration (DAPG's schedule); 1: constant
  minibatch_size: 1024        # pairs per PPO minibatch
  warm_start: true            # in the DAgger warm start too
  compile: true               # torch.compile the optimiser's plant step
  store: null                 # folder of demonstration files (null: $HARV_CACHE_DIR/demos)
  visited: null               # DAgger: also bound the states this controller visits from the
                              # same draws (e.g. rl=docs/policies/latch_tracking/seed0; null: off)
  resets: 0.0                 # share of PPO's episodes started from a state of a demonstrated
                              # recovery, before its recovery (reference state initialisation; 0: off)
# Temporally correlated exploration (harv_torchrl.training.colored_noise): PPO's samples drawn
# from Gaussian sequences with a 1/f**color spectrum, per aircraft and surface, instead of
# independently each control period (Hollenstein et al., AAAI 2024: 0.5 best for PPO on average).
exploration:
  color: 0.0                  # 0: white noise (TorchRL's own sampling); 1: pink; 2: red
  horizon: 1024               # control periods per drawn sequence (the lowest frequency)
critic_warmup_iters: 5        # PPO iterations that fit only the critic after a warm start
