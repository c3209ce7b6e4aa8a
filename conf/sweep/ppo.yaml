# @package hydra.sweeper
# An Optuna (TPE) search over PPO's main knobs, minimising what train.py returns
# (harv_torchrl.training.logging.objective: minus the validation score, chatter priced in,
# or the seed spin's altitude lost). Run: python train.py -m hydra/sweeper=optuna +sweep=ppo
# (pip install -e '.[sweep]'); compare the runs in TensorBoard's HParams tab or harv summarize.
sampler:
  seed: 0
direction: minimize
study_name: harv_ppo
n_trials: 16
n_jobs: 1
params:
  algo.lr: interval(1e-4, 1e-3)
  algo.entropy_coeff: interval(0.0, 0.01)
  algo.clip_epsilon: choice(0.1, 0.2, 0.3)
  reward.action_rate.weight: interval(0.0, 0.05)
