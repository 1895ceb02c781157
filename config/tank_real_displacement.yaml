# The paper's 1.4 m tank bench, calibrated, test 3 (sudden displacements): with paper mode it scores
# near the paper's Table 2 MSE (benchmarks/tank_calibration.py). Use with config/casts/tank.yaml.
# Each plant value is one the bench plausibly had; the paper gives the gain, the limit and the
# sensor, the rest is chosen within what those parts do (docs/benchmarks.md, calibrated tank).
'/**':
  ros__parameters:
    # Identified from the tank's open-loop descent, Eq. (16): 0.1e-3 m per pulse (the 1.8 deg
    # stepper through the 1:10 worm onto the 0.10 m drum gives 0.31e-3 m per full step; the
    # driver's microstepping and drag make the rest).
    depth_per_pulse: 1.0e-4
    # Faster steps make the motor malfunction (Section 3.1).
    max_pulse_rate: 1500.0
    # The tank is 1.4 m deep: keep 0.1 m off its floor.
    max_depth: 1.3
    # The sensor's noise reads the payload up to 1 cm above the surface while it floats there:
    # a cast that ends at 0 m is not refused its last millimetres on the noise.
    surface_margin: -0.01
'/**/sim_plant':
  ros__parameters:
    # The identified gain is the plant's: the controller's model is right about it.
    gain: 1.0e-4
    # Payout speed follows the pulse rate with 0.15 s: the payload's inertia and drag and the
    # tether's stretch. An open-loop descent to the tank floor (about 10 s) shows it only as a
    # 0.02 m offset, which is why the identification found the time constant negligible.
    lag: 0.15
    # Worm-gear backlash: about 1 deg at the drum (a small 1:10 worm gearbox), which at
    # 1e-4 m per pulse on a 0.10 m drum (0.057 deg a pulse) is 17 pulses, 1.7 mm of cable.
    backlash_pulses: 17.0
    # MS5837-30BA at OSR 8192: 0.2 mbar RMS, about 2 mm of water.
    noise_std: 0.002
    # Its output steps, 0.2 mbar: about 2 mm of water.
    sensor_resolution: 0.002
    # Pressure and temperature conversions of 17 ms each at OSR 8192, the I2C read-out and
    # the microcontroller's loop (it also prints every sample): the reading is 60 ms old.
    sensor_delay: 0.06
    # The drum's 0.10 m radius holds the tank's 1.4 m of cable in one layer (2.2 turns):
    # drum layers stay off (drum_core_diameter 0), the payout per pulse is gain throughout.
    # The paper's test 3: the sensor pulled up 5 cm just after 4 s on the descent and at 14 s
    # in the 0.25 m hold, each time for 1.5 s before it was let go (Figures 20, 21).
    displacement_times: [4.2, 14.0]
    displacement_offsets: [0.05, 0.05]
    displacement_durations: [1.5, 1.5]
'/**/stepper_pfm':
  ros__parameters:
    # A payload pulled up while the winch pays out is slack cable, which the default stall
    # check (depth following less than 0.3 of the pulses over 2 s) rightly stops for; the
    # paper's bench had no such check and rode through, so here it judges against 0.1.
    stall_fraction: 0.1
'/**/dmc_controller':
  ros__parameters:
    # dmc mode models what the calibration found beyond the identified gain (paper mode keeps
    # the published model, Eq. 16): the payout's 0.15 s lag behind the pulse rate and the
    # sensor's 60 ms delay. Without them the moves chase their own late effect.
    model_payout_lag: 0.15
    model_delay: 0.06
    # The MS5837's noise as it is, 2 mm: the estimator trusts the readings that much.
    noise_std: 0.002
    # The limit of test 2 and the displacements of test 3 each ask for full-speed
    # corrections: the strongest move suppression the settings allow, and a disturbance
    # speed that changes slowly, spend the pulse-rate changes on those alone (test 3's
    # pulse-rate variation 0.135 -> 0.093 of paper mode's; a change from test 1's tuning).
    move_weight: 0.05
    disturbance_accel: 0.005
