# A moderate sea: a JONSWAP swell of Hs 0.5 m, Tp 6 s (gamma 3.3) under the buoy.
# The bench winch of config/bench.yaml (paper Eq. 15: 0.5e-3 m/pulse, 1500 Hz) on a buoy with
# an IMU (buoy/imu at 20 Hz) and heave compensation in dmc mode. Laid over the bench:
#   --params config/bench.yaml --params config/sea_moderate.yaml --cast config/casts/shallow.yaml
# benchmarks/sea_state.py scores it.
'/**/sim_plant':
  ros__parameters:
    wave_height: 0.5
    wave_period: 6.0
    wave_peak_enhancement: 3.3
    imu_period: 0.05
'/**/dmc_controller':
  ros__parameters:
    heave_compensation: true
    # About 1.7 Tp: the swell's longest periods, no longer (longer lets IMU noise in).
    heave_max_period: 10.0
    heave_oscillators: 60
    heave_prediction_time: 1.0
'/**/stepper_pfm':
  ros__parameters:
    # The heave moves the cable by up to a metre in a couple of seconds while the pressure
    # follows only part of it: stalls are judged over whole waves, on a travel the heave alone
    # does not reach. A payload caught fast on the way down is still stopped.
    stall_time: 10.0
    stall_travel: 0.6
