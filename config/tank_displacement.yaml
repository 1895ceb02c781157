# The paper's 1.4 m tank, test 3: the payload is pulled up 5 cm for 1.5 s on the descent (4.2 s)
# and during the 0.25 m hold (14 s). Identified model, Eq. (16): 0.1e-3 m per
# pulse. Use with config/casts/tank.yaml.
'/**':
  ros__parameters:
    depth_per_pulse: 1.0e-4
    max_pulse_rate: 1500.0
    max_depth: 1.3
    # The sensor's 5 mm of noise reads the payload up to 1 cm above the surface while it floats
    # there: a cast that ends at 0 m is not refused its last millimetres on the noise.
    surface_margin: -0.01
'/**/sim_plant':
  ros__parameters:
    gain: 1.0e-4
    noise_std: 0.005
    displacement_times: [4.2, 14.0]
    displacement_offsets: [0.05, 0.05]
    displacement_durations: [1.5, 1.5]
