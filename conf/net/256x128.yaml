# The paper's network: [256, 128] Tanh, actor and critic (any WIDTHxWIDTH... spec also works: net=400x300).
hidden: [256, 128]
activation: tanh
init_log_std: -0.5
scale_lb: 1.0e-4
loc_bound: null            # e.g. 4.0: the pre-tanh mean within +/-4 (SoftBound); null: unbounded
action: position           # position (rad) | position_observed (rad; the policy also observes its
                           # last command) | rate (rad/s within the actuator rate limits; it also
                           # observes its last command): transforms/surface_rate.py
rate_scale: 1.0            # net.action=rate: the rates allowed, x the actuator rate limits
