# The paper's simulated bench (Section 3.1): design model, Eq. (15): 0.5e-3 m per pulse, a
# 10 m water column, white sensor noise. Use with config/casts/shallow.yaml or deep.yaml.
'/**':
  ros__parameters:
    depth_per_pulse: 0.5e-3
    max_pulse_rate: 1500.0
    max_depth: 10.0
'/**/sim_plant':
  ros__parameters:
    gain: 0.5e-3
    noise_std: 0.005
