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

import pytest

from tether_mpc.core.plant import PlantSettings
from tether_mpc.core.plant import WinchPlant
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
