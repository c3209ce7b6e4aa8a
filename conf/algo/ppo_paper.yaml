# The paper's PPO settings where it gives them (lr 5e-5, discount 0.99, no entropy bonus; SB3's
# defaults otherwise: GAE 0.95, clip 0.2, 10 epochs); batch sizes as in ppo.yaml.
defaults:
  - ppo
  - _self_
lr: 5.0e-5
gamma: 0.99
lr_schedule: constant
entropy_coeff: 0.0
epochs: 10
