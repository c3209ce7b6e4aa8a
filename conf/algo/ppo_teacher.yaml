# PPO warm-started by DAgger (the teacher block is in ppo.yaml). The teacher is pare_smc: PARE
# while the aircraft rotates faster than 1 rad/s (a developed spin), the sliding-mode controller
# below. With the SMC alone (algo.teacher.name=smc, the previous default) the policy inherited
# the SMC's 4,500-ft seed-spin recovery; docs/experiments.md, "What mattered".
defaults:
  - ppo
  - _self_
teacher:
  name: pare_smc
# The optimiser as a teacher in PPO: the best-known recoveries of 128 training draws (warm
# starts the SMC and the previous generalist), imitated beside PPO's loss at 0.98**iteration.
# With eval.validation.smoothness it trains and keeps a policy that flies without chatter
# (docs/experiments.md, "The smooth default"). The bound is computed once (16 min on a 2-core
# CPU) and cached; this one ships with the package (harv_torchrl/data/demos). algo.demos.n=0
# turns it off (needed for net=gru|lstm, env.throttle=true or another env.control_period).
demos:
  n: 128
  warm: smc,rl=docs/policies/generalist
  decay: 0.98
  warm_start: false
