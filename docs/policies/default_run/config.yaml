env:
  name: spin
  num_envs: 1024
  reset_mode: spin
  target_alpha: null
  target_alpha_range:
  - -0.0873
  - 0.6981
  control_period: 0.1
  max_seconds: 60.0
  failure_penalty: 1000.0
  ground: truncate_recovered
  actuator: ideal
  integrator: rk4
  handover_noise: 0.5
  bank_size: 64
  bank_noise: 1.0
  hold_seconds: 30.0
  thrust: 1000.0
  compile_plant: true
  validate_actions: false
  stagger_start: true
reward:
  name: pbrs
  two_phase:
    w_p1: 0.3
    w_p21: 0.3
    w_p22: 0.05
    threshold: 0.17
    indicator: rate_norm
    bonus_tol: 0.017
    bonus_alpha: 5.0
    bonus_beta: 3.0
    bonus_mu: 3.0
    w_action: 1.0
    w_alpha: 30
    w_beta: 10.0
    w_mu: 3.0
  shaping:
    w_p21: 0.3
    terminal_potential: zero
    scale: 10.0
    w_beta: 1.0
    w_mu: 1.0
net:
  hidden:
  - 256
  - 128
  activation: tanh
  init_log_std: -0.5
  scale_lb: 0.0001
algo:
  lr: 0.0003
  lr_schedule: linear
  gamma: 0.995
  gae_lambda: 0.95
  clip_epsilon: 0.2
  epochs: 5
  minibatch_size: 4096
  entropy_coeff: 0.001
  critic_coeff: 0.5
  loss_critic_type: smooth_l1
  max_grad_norm: 0.5
  frames_per_batch: 32768
  total_frames: 10000000
  critic_input: privileged
logger:
  backend: tensorboard
seed: 0
device: cpu
threads: 1
progress: false
resume: null
eval:
  every: 15
  seconds: 90
  stop_when_recovered: false
checkpoint:
  every: 10
