# python train.py [group=option ...] [key=value ...]   (see docs/training.md)
defaults:
  - env: mixed          # the generalist: seed spins + departures + box upsets, randomised
  - reward: pbrs
  - net: 256x128
  - algo: ppo_teacher   # DAgger warm start from the SMC, then PPO; algo=ppo is pure PPO
  - logger: tensorboard
  - _self_

seed: 0
device: cpu          # cpu | cuda | cuda:N
threads: 1           # torch CPU threads; 1 is fastest on a shared 2-core machine
progress: true       # tqdm progress bar
resume: null         # a run directory or checkpoint.pt to continue from

eval:
  every: 15          # iterations between deterministic seed-spin evaluations
  seconds: 90        # flight time after handover in the evaluation
  stop_when_recovered: false   # end training at the first evaluation that recovers
  validation:        # a validation split of the training distribution by seed (TensorBoard
    n: 64            # eval/validation_*; best_policy.pt is chosen on it): departures (0 = off)
    spins: 16        # and noisy seed-spin handovers (never the exact seed spin)
    every: 20        # iterations between validations
    seconds: 60      # flight per aircraft (whole flights; with smoothness 0 the batch stops once all recovered)
    smoothness: 0.25 # 0: altitude only; > 0: the score also prices chatter,
    tv_allowance: 10.0   # weight * max(0, ln(TV p90 / tv_allowance)), surface total variation in rad
checkpoint:
  every: 10          # iterations between checkpoints (a crash loses at most this many)

hydra:
  run:
    dir: outputs/runs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${harv_short:${hydra.job.override_dirname}}   # long lists: head+hash
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [resume, progress, threads]   # plumbing that does not change the result
