# PPO warm-started by DAgger (the teacher block is in ppo.yaml). The teacher is pare_smc: PARE
# while the aircraft rotates faster than 1 rad/s (a developed spin), the sliding-mode controller
# below. With the SMC alone (algo.teacher.name=smc, the previous default) the policy inherited
# the SMC's 4,500-ft seed-spin recovery; docs/experiments.md, "What mattered".
defaults:
  - ppo
  - _self_
teacher:
  name: pare_smc
