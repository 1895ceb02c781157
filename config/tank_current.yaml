# The paper's 1.4 m tank, test 2: a constant cross-current holds the tether 50 deg off vertical
# from the start (depth = payout * cos 50 deg), so the motor must pay out 1.56x faster and
# reaches 1500 Hz on the descent. Identified model, Eq. (16): 0.1e-3 m per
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
    cable_angle_deg: 50.0
