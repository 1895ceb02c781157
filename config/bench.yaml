# The paper's simulated bench (Section 3.1): design model, Eq. (15): 0.5e-3 m per pulse, a
# 10 m water column, white sensor noise. Use with config/casts/shallow.yaml or deep.yaml.
'/**':
  ros__parameters:
    depth_per_pulse: 0.5e-3
    max_pulse_rate: 1500.0
    max_depth: 10.0
    # The sensor's 5 mm of noise reads the payload up to 1 cm above the surface while it floats
    # there: a cast that ends at 0 m is not refused its last millimetres on the noise.
    surface_margin: -0.01
'/**/sim_plant':
  ros__parameters:
    gain: 0.5e-3
    noise_std: 0.005
