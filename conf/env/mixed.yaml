# The generalist's training distribution (the default): per aircraft, a seed-spin handover, a
# departure, or an in-domain box upset, with domain randomisation on (docs/training.md, "The default run").
defaults:
  - departure
  - _self_
name: mixed
reset_mode: mixed
mixture: {spin: 0.25, departure: 0.5, upset: 0.25}
upsets:                      # box upsets kept inside the data (alpha <= 75 deg), rad and rad/s
  V: [150.0, 450.0]
  alpha: [0.349, 1.309]      # 20-75 deg
  beta: [-0.349, 0.349]
  p: [-1.5, 1.5]
  q: [-0.5, 0.5]
  r: [-2.0, 2.0]
  mu: [-3.1416, 3.1416]
  gamma: [-1.5708, 0.0]
  h: [9000.0, 25000.0]
# Domain randomisation, as the robustness benchmark flies it
param_spread: {coef: 0.2, mass: 0.2, inertia: 0.2}
actuator: rate_limited
obs_noise: 0.0               # x OBS_NOISE_STD (harv_torchrl.envs.spin_env); 1 = sensor grade
action_delay: 0              # 1: every command acts one control period late
