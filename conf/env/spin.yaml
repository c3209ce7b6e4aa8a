# The paper's scenario: handover after the 30 s pro-spin hold. A structured config: the fields of
# EnvOptions, which validates them (docs/training.md, "Bad input").
_target_: harv_torchrl.envs.EnvOptions
name: spin
num_envs: 1024                # aircraft stepped in one batch
reset_mode: spin
target_alpha: null            # null: sample alpha_d in target_alpha_range each episode (paper)
target_alpha_range: [-0.0873, 0.6981]   # rad, [-5, 40] deg
control_period: 0.1           # s between actions (10 integrator steps of 0.01 s)
max_seconds: 60.0             # training episodes (evaluation flies eval.seconds); env default 200 s
failure_penalty: 1000.0
ground: truncate_recovered    # terminate | truncate | truncate_recovered: ground impact is a
                              # failure only before recovery (the trimmed glide reaches the ground
                              # anyway); evaluation always terminates there
actuator: ideal               # ideal | rate_limited
integrator: rk4
handover_noise: 0.5           # x S0_NOISE_STD on the handover state
bank_size: 64
bank_noise: 1.0
hold_seconds: 30.0
thrust: 1000.0                # lbf, idle
throttle: false               # true: the throttle (0 idle .. 1 military power) as a 4th action,
                              # beyond the paper, which holds thrust at idle (docs/experiments.md, "Throttle")
compile_plant: true           # torch.compile the plant step (one-off compile, then ~8x faster);
                              # or a mode: reduce-overhead (CUDA graphs on a GPU), max-autotune
validate_actions: false       # true: raise on non-finite actions (a host sync every step)
stagger_start: true            # desynchronise the N episodes (first episode random length)
