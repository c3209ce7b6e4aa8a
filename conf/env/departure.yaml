# Departures flown into by the plant (harv_torchrl.envs.departures.DepartureDistribution):
# wings-level entry, aft stick + random aileron/rudder held, handover post-stall.
defaults:
  - spin
  - _self_
name: departure
reset_mode: departure
departure_bank_size: 4096
departure_seed: 0            # training bank; the benchmark's held-out departures use other seeds
departures:                  # every field of DepartureDistribution (degrees, ft/s, ft, lbf, s)
  V: [200.0, 600.0]          # entry airspeed
  h: [12000.0, 30000.0]      # entry altitude
  alpha_deg: [0.0, 12.0]     # entry angle of attack
  beta_deg: [0.0, 0.0]
  p: [0.0, 0.0]
  q: [0.0, 0.0]
  r: [0.0, 0.0]
  mu_deg: [-30.0, 30.0]      # entry bank
  gamma_deg: [-10.0, 30.0]   # entry flight-path angle
  de_deg: [-25.0, -15.0]     # aft stick held
  da_deg: [-25.0, 25.0]
  dr_deg: [-30.0, 30.0]
  thrust: [1000.0, 1000.0]
  hold: [2.0, 10.0]          # s the input is held
  sign_coupled: false
  post_stall_alpha_deg: 25.0 # kept when alpha >= this or |omega| >= post_stall_rate at handover
  post_stall_rate: 0.5
  min_rate: 0.0
  min_handover_altitude: 5000.0
handover_noise: 0.5
