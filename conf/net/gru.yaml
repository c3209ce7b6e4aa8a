# A recurrent policy (the paper's first item of future work): TorchRL's GRUModule of
# recurrent_size units reads the normalised observation, then the [256, 128] MLP gives the
# TanhNormal mean. PPO learns it from whole 32-step rows (truncated BPTT from the collected hidden
# state); the critic stays an MLP (it reads the privileged state). net=lstm uses an LSTMModule.
hidden: [256, 128]
recurrent: gru               # gru | lstm | null (an MLP policy)
recurrent_size: 128
activation: tanh
init_log_std: -0.5
scale_lb: 1.0e-4
loc_bound: null            # e.g. 4.0: the pre-tanh mean within +/-4 (SoftBound); null: unbounded
action: position           # position (rad) | position_observed (rad; the policy also observes its
                           # last command) | rate (rad/s within the actuator rate limits; it also
                           # observes its last command): transforms/surface_rate.py
rate_scale: 1.0            # net.action=rate: the rates allowed, x the actuator rate limits
