env:
  _target_: harv_torchrl.envs.EnvOptions
  name: mixed
  num_envs: 1024
  reset_mode: mixed
  target_alpha: null
  target_alpha_range:
  - -0.0873
  - 0.6981
  control_period: 0.1
  max_seconds: 60.0
  failure_penalty: 1000.0
  ground: truncate_recovered
  actuator: rate_limited
  integrator: rk4
  handover_noise: 0.5
  bank_size: 64
  bank_noise: 1.0
  hold_seconds: 30.0
  thrust: 1000.0
  throttle: false
  compile_plant: true
  validate_actions: false
  stagger_start: true
  departure_bank_size: 4096
  departure_seed: 0
  departures:
    V:
    - 200.0
    - 600.0
    h:
    - 12000.0
    - 30000.0
    alpha_deg:
    - 0.0
    - 12.0
    beta_deg:
    - 0.0
    - 0.0
    p:
    - 0.0
    - 0.0
    q:
    - 0.0
    - 0.0
    r:
    - 0.0
    - 0.0
    mu_deg:
    - -30.0
    - 30.0
    gamma_deg:
    - -10.0
    - 30.0
    de_deg:
    - -25.0
    - -15.0
    da_deg:
    - -25.0
    - 25.0
    dr_deg:
    - -30.0
    - 30.0
    thrust:
    - 1000.0
    - 1000.0
    hold:
    - 2.0
    - 10.0
    sign_coupled: false
    post_stall_alpha_deg: 25.0
    post_stall_rate: 0.5
    min_rate: 0.0
    min_handover_altitude: 5000.0
  mixture:
    spin: 0.25
    departure: 0.5
    upset: 0.25
  upsets:
    V:
    - 150.0
    - 450.0
    alpha:
    - 0.349
    - 1.309
    beta:
    - -0.349
    - 0.349
    p:
    - -1.5
    - 1.5
    q:
    - -0.5
    - 0.5
    r:
    - -2.0
    - 2.0
    mu:
    - -3.1416
    - 3.1416
    gamma:
    - -1.5708
    - 0.0
    h:
    - 9000.0
    - 25000.0
  param_spread:
    coef: 0.2
    mass: 0.2
    inertia: 0.2
  obs_noise: 0.0
  action_delay: 0
reward:
  name: pbrs
  two_phase:
    _target_: harv_torchrl.transforms.TwoPhaseReward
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
    w_alpha: 30.0
    w_beta: 10.0
    w_mu: 3.0
    bonus_in_phase1: false
    bonus_after_recovery: false
    tracking_after_recovery: true
  shaping:
    _target_: harv_torchrl.transforms.PotentialShaping
    w_p21: 0.3
    terminal_potential: zero
    scale: 10.0
    w_beta: 1.0
    w_mu: 1.0
  action_rate:
    _target_: harv_torchrl.transforms.ActionRatePenalty
    weight: 0.01
  altitude:
    _target_: harv_torchrl.transforms.AltitudePenalty
    weight: 300.0
    until_recovered: true
    scale_ft: 300.0
  altitude_relative: null
net:
  hidden:
  - 256
  - 128
  activation: tanh
  init_log_std: -0.5
  scale_lb: 0.0001
  loc_bound: null
  action: position
  rate_scale: 1.0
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
  behaviour_log_prob: collected
  frames_per_batch: 32768
  total_frames: 10000000
  smoothness:
    temporal: 0.0
    spatial: 0.0
    sigma: 0.05
    warm_start: false
  critic_input: privileged
  teacher:
    name: pare_smc
    iterations: 8
    steps: 64
    epochs: 4
    minibatch_size: 4096
    lr: 0.001
    beta_end: 0.0
    init_std: 0.2
    max_samples: 1000000
    options: null
  demos:
    'n': 128
    seed: 0
    warm: smc,rl=docs/policies/generalist
    iterations: 150
    seconds: 90.0
    tail_s: 5.0
    weight: 1.0
    decay: 0.98
    minibatch_size: 1024
    warm_start: false
    compile: true
    store: null
  critic_warmup_iters: 5
logger:
  _target_: harv_torchrl.training.logging.RunLogger
  backend: tensorboard
seed: 2
device: cpu
threads: 1
progress: false
resume: null
eval:
  every: 15
  seconds: 90
  stop_when_recovered: false
  validation:
    'n': 64
    spins: 16
    every: 20
    seconds: 60
    smoothness: 0.25
    tv_allowance: 10.0
checkpoint:
  every: 10
