# Parameters of every tether_mpc node, at their defaults (ROS 2 --params-file format).
# The /** section applies to every node: the winch limits several nodes need.
# A node's own section overrides it. The offline simulator reads this file the same way.
'/**':
  ros__parameters:
    # Largest step pulse rate either way; faster makes the motor malfunction [Hz] (range 1.0 .. 20000.0)
    max_pulse_rate: 1500.0
    # Largest change of pulse rate per second (motor acceleration) [Hz/s] (range 1.0 .. 1000000.0)
    max_pulse_accel: 6000.0
    # Nominal payload travel per step pulse (paper Eq. 15: 0.5e-3, Eq. 16: 0.1e-3); converts speed commands to pulse rates [m/pulse] (range 1e-07 .. 0.1)
    depth_per_pulse: 0.0005

depth_sensor:
  ros__parameters:
    # Water density: 997 fresh, 1029 sea [kg/m^3] (range 900.0 .. 1100.0)
    fluid_density: 1029.0
    # Local gravity [m/s^2] (range 9.7 .. 9.9)
    gravity: 9.80665
    # Pressure at the surface (atmospheric); set by a tare [Pa] (range 50000.0 .. 120000.0)
    surface_pressure: 101325.0

trajectory_publisher:
  ros__parameters:
    # Deepest setpoint allowed (cable length, site depth) [m] (range 0.0 .. 11000.0)
    max_depth: 10.0
    # Fraction of the motor speed and acceleration a planned move may use; the rest is left to the controller for disturbances (range 0.05 .. 1.0)
    speed_fraction: 0.8

dmc_controller:
  ros__parameters:
    # Controller: dmc (ours) or paper (the published baseline) (one of: dmc, paper)
    mode: dmc
    # Control period [s] (range 0.001 .. 1.0)
    control_period: 0.05
    # Prediction horizon N (also the step-response length) [samples] (range 2 .. 5000)
    prediction_horizon: 150
    # Control horizon nu (future moves optimised) [moves] (range 1 .. 50)
    control_horizon: 15
    # Depth per pulse of the prediction model; 0 uses depth_per_pulse [m/pulse] (range 0.0 .. 0.1)
    model_gain: 0.0
    # First-order lag of the prediction model [s] (range 0.0 .. 10.0)
    model_lag: 0.0
    # Weight on the mean squared tracking error over the horizon (dmc mode) [1/m^2] (range 1e-06 .. 1000000.0)
    error_weight: 1.0
    # Weight on squared changes of commanded speed (move suppression, dmc mode) [s^2/m^2] (range 0.0 .. 1000000000.0)
    move_weight: 0.005
    # Expected depth measurement noise (sets the estimator gains, dmc mode) [m] (range 1e-06 .. 1.0)
    noise_std: 0.005
    # How fast unmodelled payload speed may change: currents, gain error (sets the estimator gains, dmc mode) [m/s^2] (range 1e-06 .. 100.0)
    disturbance_accel: 0.05
    # An innovation larger than this many noise_std is taken whole as a sudden displacement instead of being filtered; 0 turns it off (dmc mode) [noise std] (range 0.0 .. 100.0)
    jump_sigmas: 4.0

sim_plant:
  ros__parameters:
    # True cable payout per step pulse [m/pulse] (range 1e-07 .. 0.1)
    gain: 0.0005
    # First-order lag from pulse rate to payout speed [s] (range 0.0 .. 10.0)
    lag: 0.0
    # White noise on the measured depth [m] (range 0.0 .. 1.0)
    noise_std: 0.005
    # Angle a cross-current holds the tether off vertical [deg] (range 0.0 .. 80.0)
    cable_angle_deg: 0.0
    # Start times of sudden displacements of the payload [s] (at least 0)
    # displacement_times: []  (empty by default; ROS 2 parameter files cannot hold an empty list)
    # How far each displacement pulls the payload up [m] (range -100.0 .. 100.0)
    # displacement_offsets: []  (empty by default; ROS 2 parameter files cannot hold an empty list)
    # How long each displacement lasts before release [s] (at least 0)
    # displacement_durations: []  (empty by default; ROS 2 parameter files cannot hold an empty list)
    # Payload depth (and cable out) at the start [m] (range 0.0 .. 11000.0)
    initial_depth: 0.0
    # Seed of the sensor noise (range 0 .. 2147483647)
    seed: 1
