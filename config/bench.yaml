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
'/**/dmc_controller':
  ros__parameters:
    # The paper's rule for N is the steps an open-loop descent takes to the bottom: here 10 m at
    # 1500 Hz (0.75 m/s), 13.3 s. The deep cast's descent binds the limit for seconds, and a
    # horizon that sees further plans the limited descent better (dmc's noise-free MSE 0.0321
    # -> 0.0259 m^2; the clairvoyant bound 0.0244). 9.5 s is as far as the setpoint preview
    # reaches (trajectory_publisher.preview_time 10 s, less its 0.25 s period). Both modes use it.
    prediction_horizon: 190
    # Twice the moves over the longer horizon, the first ones as fine as before.
    control_horizon: 30
