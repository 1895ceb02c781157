# Copyright 2026 The tether_mpc authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""Simulated winch plant (no ROS)."""

import math

import numpy as np
import pytest

from tether_mpc.core.plant import PlantSettings
from tether_mpc.core.plant import WinchPlant
from tether_mpc.core.sea import SeaSettings
from tether_mpc.core.settings import SettingsError
from tether_mpc.core.settings import WinchLimits

LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=1e-4)


def quiet(**changes):
    return PlantSettings(noise_std=0.0, gain=1e-4, **changes)


def test_pulses_pay_out_through_the_plant_gain():
    plant = WinchPlant(quiet(), LIMITS.replaced(max_pulse_accel=1e6), 0.1)
    for _ in range(10):
        plant.step(1000.0, plant.period)
    assert plant.depth == pytest.approx(1e-4 * 1000.0 * 1.0)
    assert plant.pulses == pytest.approx(1000.0)


def test_cross_current_shortens_depth_by_the_cosine():
    plant = WinchPlant(quiet(cable_angle_deg=60.0), LIMITS.replaced(max_pulse_accel=1e6), 0.1)
    for _ in range(10):
        plant.step(1000.0, plant.period)
    assert plant.cable_out == pytest.approx(0.1)
    assert plant.depth == pytest.approx(0.1 * math.cos(math.radians(60.0)))


def test_motor_limits_bind_inside_the_plant():
    plant = WinchPlant(quiet(), LIMITS, 0.05)
    plant.step(5000.0, plant.period)
    assert plant.applied_rate == pytest.approx(300.0)  # 6000 Hz/s for 50 ms
    for _ in range(20):
        plant.step(5000.0, plant.period)
    assert plant.applied_rate == 1500.0


def test_lag_delays_the_payout():
    fast = WinchPlant(quiet(), LIMITS.replaced(max_pulse_accel=1e6), 0.05)
    slow = WinchPlant(quiet(lag=0.5), LIMITS.replaced(max_pulse_accel=1e6), 0.05)
    fast.step(1000.0, fast.period)
    slow.step(1000.0, slow.period)
    # Exact: travel = f (dt - tau (1 - exp(-dt / tau))).
    assert slow.cable_out == pytest.approx(1e-4 * 1000.0 * (0.05 - 0.5 * (1 - math.exp(-0.1))))
    assert slow.cable_out < fast.cable_out


def test_a_longer_step_travels_as_far_as_the_periods_it_spans():
    # The node steps by the time that really passed when its timer runs late.
    fast_motor = LIMITS.replaced(max_pulse_accel=1e6)
    regular = WinchPlant(quiet(lag=0.3), fast_motor, 0.05)
    late = WinchPlant(quiet(lag=0.3), fast_motor, 0.05)
    for _ in range(20):
        regular.step(1000.0, regular.period)
    for _ in range(10):
        late.step(1000.0, 0.1)
    assert late.time == pytest.approx(regular.time)
    assert late.cable_out == pytest.approx(regular.cable_out, rel=1e-9)  # the lag is exact
    for bad in (0.0, -0.1, math.nan):
        with pytest.raises(ValueError, match='dt must be'):
            late.step(1000.0, bad)


def test_displacement_pulls_up_then_releases():
    settings = quiet(initial_depth=1.0, displacement_times=(0.2,), displacement_offsets=(0.05,),
                     displacement_durations=(0.3,))
    plant = WinchPlant(settings, LIMITS, 0.1)
    depths = [plant.step(0.0, plant.period) for _ in range(7)]
    assert depths == pytest.approx([1.0, 0.95, 0.95, 0.95, 1.0, 1.0, 1.0])


def test_payload_never_rises_above_the_surface():
    plant = WinchPlant(quiet(initial_depth=0.01), LIMITS, 0.1)
    for _ in range(50):
        plant.step(-1500.0, plant.period)
    assert plant.depth == 0.0 and plant.cable_out == 0.0


def test_noise_is_seeded_and_white():
    readings = []
    for _ in range(2):
        plant = WinchPlant(PlantSettings(noise_std=0.01, seed=5), LIMITS, 0.1)
        readings.append([plant.step(0.0, plant.period) for _ in range(2000)])
    assert readings[0] == readings[1]
    import numpy as np
    values = np.array(readings[0])
    assert np.std(values) == pytest.approx(0.01, rel=0.1)
    assert abs(np.corrcoef(values[:-1], values[1:])[0, 1]) < 0.1


def test_mismatched_displacement_lists_are_refused():
    with pytest.raises(SettingsError, match='same length'):
        PlantSettings(displacement_times=(1.0, 2.0), displacement_offsets=(0.05,),
                      displacement_durations=(1.0,))
    with pytest.raises(SettingsError, match='cable_angle_deg: 85.0 deg is above'):
        PlantSettings(cable_angle_deg=85.0)


def test_the_defaults_read_the_true_depth_plus_the_seeded_noise_as_before():
    # Every effect added since is off by default: the readings are the old plant's exactly.
    import numpy as np
    plant = WinchPlant(PlantSettings(gain=1e-4, noise_std=0.01, seed=9), LIMITS, 0.05)
    rng = np.random.default_rng(9)
    expected = [plant.depth + rng.normal(0.0, 0.01)]
    readings = [plant.measured_depth]
    for _ in range(50):
        readings.append(plant.step(800.0, plant.period))
        expected.append(plant.depth + rng.normal(0.0, 0.01))
    assert readings == expected


def drum_settings(**changes):
    # 10 turns a layer; layer centres 0.105, 0.115, 0.125 m; 20 m of cable: three layers.
    return quiet(drum_core_diameter=0.2, drum_cable_diameter=0.01, drum_width=0.1,
                 cable_length=20.0, **changes)


def test_drum_layers_shrink_the_payout_per_pulse_as_cable_pays_out():
    from tether_mpc.core.drum import Drum
    drum = Drum(0.2, 0.01, 0.1, 20.0)
    fast_motor = LIMITS.replaced(max_pulse_accel=1e6, max_pulse_rate=20000.0)
    plant = WinchPlant(drum_settings(), fast_motor, 0.01)
    plain = WinchPlant(quiet(), fast_motor, 0.01)
    assert plant.payout_per_pulse == 1e-4  # gain is the payout per pulse at the start
    expected = 0.0
    for _ in range(1000):
        # The radius changes only at a layer change: stepping 0.02 m at a time follows it.
        expected += 1e-4 * drum.gain_ratio(expected, 0.0) * 20000.0 * 0.01
        plant.step(20000.0, plant.period)
        plain.step(20000.0, plain.period)
    assert plain.cable_out == pytest.approx(1e-4 * 20000.0 * 10.0, abs=0.02)  # the ramp-up
    # 200000 pulses pay out 6.18 m at 0.125 m, 7.23 m at 0.115 m and the rest at 0.105 m.
    assert plant.cable_out == pytest.approx(expected, abs=0.03)
    assert 13.82 < plant.cable_out < 19.0
    assert plant.cable_out < plain.cable_out
    assert plant.payout_per_pulse == pytest.approx(1e-4 * 0.105 / 0.125)


def test_cable_out_stops_at_the_cable_length():
    plant = WinchPlant(quiet(cable_length=0.05), LIMITS.replaced(max_pulse_accel=1e6), 0.1)
    for _ in range(10):
        plant.step(1000.0, plant.period)
    assert plant.cable_out == 0.05 and plant.depth == 0.05


def test_a_cable_shorter_than_the_start_needs_is_refused():
    with pytest.raises(SettingsError, match='cable_length .* must exceed'):
        quiet(initial_depth=5.0, cable_angle_deg=60.0, cable_length=9.0)  # 10 m out
    quiet(initial_depth=5.0, cable_angle_deg=60.0, cable_length=10.5)
    with pytest.raises(SettingsError, match='drum_cable_diameter: 0.0 m is below'):
        drum_settings().replaced(drum_cable_diameter=0.0)


def test_backlash_takes_up_pulses_after_each_reversal():
    fast_motor = LIMITS.replaced(max_pulse_accel=1e6)
    plant = WinchPlant(quiet(initial_depth=1.0, backlash_pulses=150.0), fast_motor, 0.1)
    # Engaged paying out at the start: the first pay-out moves at once.
    plant.step(1000.0, plant.period)
    assert plant.cable_out == pytest.approx(1.0 + 100 * 1e-4)
    # Reeling in, the first 150 pulses turn the worm through the play.
    plant.step(-1000.0, plant.period)
    assert plant.cable_out == pytest.approx(1.0 + 100 * 1e-4)
    plant.step(-1000.0, plant.period)
    assert plant.cable_out == pytest.approx(1.0 + 50 * 1e-4)
    plant.step(1000.0, plant.period)  # and again on the way back
    assert plant.cable_out == pytest.approx(1.0 + 50 * 1e-4)
    assert plant.pulses == pytest.approx(400.0)  # the motor still stepped every pulse


def test_the_sensor_reads_the_depth_of_sensor_delay_ago():
    fast_motor = LIMITS.replaced(max_pulse_accel=1e6)
    plant = WinchPlant(quiet(initial_depth=0.3, sensor_delay=0.035), fast_motor, 0.01)
    truth = [(plant.time, plant.depth)]
    readings = [plant.measured_depth]
    for k in range(30):
        readings.append(plant.step(1000.0 * math.sin(0.3 * k), plant.period))
        truth.append((plant.time, plant.depth))
    times, depths = zip(*truth)
    import numpy as np
    delayed = np.interp(np.array(times) - 0.035, times, depths)  # before the start: the start
    assert readings == pytest.approx(list(delayed), abs=1e-12)
    assert readings[:4] == [0.3] * 4
    assert max(abs(np.array(readings) - depths)) > 0.003  # the delay shows


def test_readings_are_quantised_to_the_sensor_resolution():
    plant = WinchPlant(PlantSettings(noise_std=0.003, sensor_resolution=0.002, seed=4,
                                     initial_depth=0.2), LIMITS, 0.05)
    readings = [plant.step(0.0, plant.period) for _ in range(200)]
    steps = [r / 0.002 for r in readings]
    assert all(abs(s - round(s)) < 1e-9 for s in steps)
    assert len(set(readings)) > 3  # the noise still spans several steps
    fine = WinchPlant(PlantSettings(noise_std=0.003, seed=4, initial_depth=0.2), LIMITS, 0.05)
    unquantised = [fine.step(0.0, fine.period) for _ in range(200)]
    assert readings == pytest.approx(unquantised, abs=0.001 + 1e-12)
    assert readings != unquantised


def test_the_cable_angle_grows_with_cable_out_and_stays_within_80_deg():
    fast_motor = LIMITS.replaced(max_pulse_accel=1e6)
    fast_motor = fast_motor.replaced(max_pulse_rate=20000.0)
    plant = WinchPlant(quiet(cable_angle_deg=10.0, cable_angle_deg_per_m=40.0), fast_motor, 0.1)
    for _ in range(10):
        plant.step(10000.0, plant.period)  # 0.1 m out each step
    assert plant.cable_out == pytest.approx(1.0)
    assert plant.cable_angle_deg == pytest.approx(50.0)
    assert plant.depth == pytest.approx(math.cos(math.radians(50.0)))
    for _ in range(10):
        plant.step(10000.0, plant.period)
    assert plant.cable_angle_deg == 80.0  # 90 deg clipped
    assert plant.depth == pytest.approx(2.0 * math.cos(math.radians(80.0)))
    falling = WinchPlant(quiet(cable_angle_deg=30.0, cable_angle_deg_per_m=-20.0), fast_motor,
                         0.1)
    for _ in range(20):
        falling.step(10000.0, falling.period)
    assert falling.cable_angle_deg == 0.0  # -10 deg clipped


def test_the_start_honours_initial_depth_with_an_angle_gradient():
    for gradient in (-80.0, -5.0, 5.0, 30.0, 80.0):
        plant = WinchPlant(quiet(initial_depth=0.7, cable_angle_deg=20.0,
                                 cable_angle_deg_per_m=gradient), LIMITS, 0.1)
        assert plant.depth == pytest.approx(0.7, abs=1e-12), gradient
        assert plant.measured_depth == plant.depth


SWELL = SeaSettings(wave_height=0.5, wave_period=6.0)


def test_calm_water_is_bit_for_bit_the_plant_without_a_sea():
    settings = PlantSettings(seed=3, sensor_delay=0.1)
    runs = []
    for sea in (None, SeaSettings(), SeaSettings(wave_period=9.0, wave_seed=5)):
        plant = WinchPlant(settings, LIMITS, 0.05, sea)
        runs.append([plant.step(800.0 * math.sin(0.1 * k), 0.05) for k in range(200)])
        assert plant.sea is None and plant.heave == 0.0
    assert runs[0] == runs[1] == runs[2]


def test_in_a_swell_the_payload_rides_the_heave_and_the_sensor_reads_linear_wave_theory():
    plant = WinchPlant(quiet(initial_depth=3.0), LIMITS, 0.05, SWELL)
    rows = []
    for _ in range(400):
        plant.step(0.0, 0.05)
        rows.append((plant.depth, plant.heave, plant.measured_depth,
                     plant.sea.dynamic_head(plant.time, plant.depth)))
    depth, heave, measured, dynamic = map(np.array, zip(*rows))
    # The winch holds the cable: the depth below the mean surface is 3 m less the heave.
    assert depth == pytest.approx(3.0 - heave)
    assert heave.std() > 0.08
    # The pressure adds the wave's dynamic head, so it sees only part of the heave.
    assert measured == pytest.approx(depth + dynamic)
    assert (measured - 3.0).std() < 0.45 * heave.std()


def test_at_the_surface_in_a_swell_the_sensor_reads_zero_and_rides_with_the_buoy():
    plant = WinchPlant(quiet(), LIMITS, 0.05, SWELL)
    for _ in range(100):
        plant.step(0.0, 0.05)
        assert plant.depth == pytest.approx(-plant.heave)
        # Zero under a crest; in a trough, what linear theory's decay takes off over the
        # depth the buoy is below the mean level: a second-order term.
        bound = abs(plant.heave) * np.sum(plant.sea.amplitude * plant.sea.wavenumber)
        assert abs(plant.measured_depth) <= bound + 1e-12


def test_a_payload_held_fast_in_a_swell_stays_put_as_the_buoy_heaves():
    plant = WinchPlant(quiet(initial_depth=2.0), LIMITS, 0.05, SWELL)
    plant.step(0.0, 0.05)
    plant.held = True
    caught = plant.depth
    for _ in range(200):
        plant.step(1000.0, 0.05)
        assert plant.depth == caught
    plant.held = False
    plant.step(0.0, 0.05)
    assert plant.depth != caught
