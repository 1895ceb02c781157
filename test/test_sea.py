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


"""The sea state: JONSWAP swell, its heave and pressure, and the buoy IMU (no ROS)."""

import math

import numpy as np
import pytest

from tether_mpc.core.sea import BuoyImu
from tether_mpc.core.sea import GRAVITY
from tether_mpc.core.sea import ImuSettings
from tether_mpc.core.sea import jonswap
from tether_mpc.core.sea import Sea
from tether_mpc.core.sea import SeaSettings
from tether_mpc.core.settings import SettingsError

MODERATE = SeaSettings(wave_height=0.5, wave_period=6.0)


def record(sea, duration=1800.0, dt=0.1):
    return np.array([sea.heave(t) for t in np.arange(0.0, duration, dt)])


def test_the_spectrum_peaks_at_the_peak_period_and_holds_hs_squared_over_16():
    omega = np.linspace(0.2, 6.0, 20000)
    density = jonswap(omega, 0.5, 6.0, 3.3)
    assert omega[np.argmax(density)] == pytest.approx(2.0 * math.pi / 6.0, rel=0.01)
    # DNV-RP-C205's A_gamma makes the area (Hs / 4)^2 to within a few per cent.
    area = np.sum(density) * (omega[1] - omega[0])
    assert area == pytest.approx((0.5 / 4.0) ** 2, rel=0.05)
    # gamma 1 is Pierson-Moskowitz: a lower, broader peak.
    assert jonswap(2.0 * math.pi / 6.0, 0.5, 6.0, 1.0) < density.max() / 2.0


@pytest.mark.parametrize('height, period', [(0.5, 6.0), (1.0, 8.0)])
def test_the_heave_has_the_significant_wave_height_asked_for(height, period):
    sea = Sea(SeaSettings(wave_height=height, wave_period=period))
    heave = record(sea)
    assert 4.0 * heave.std() == pytest.approx(height, rel=0.1)
    assert abs(heave.mean()) < 0.05 * height
    # The record's strongest period is near the peak period.
    spectrum = np.abs(np.fft.rfft(heave)) ** 2
    frequency = np.fft.rfftfreq(heave.size, 0.1)
    smooth = np.convolve(spectrum, np.ones(50) / 50, mode='same')
    assert 1.0 / frequency[np.argmax(smooth)] == pytest.approx(period, rel=0.15)


def test_rate_and_acceleration_are_the_derivatives_of_the_heave():
    sea = Sea(MODERATE)
    h = 1e-4
    for t in (0.0, 13.7, 250.0):
        rate = (sea.heave(t + h) - sea.heave(t - h)) / (2 * h)
        accel = (sea.heave_rate(t + h) - sea.heave_rate(t - h)) / (2 * h)
        assert sea.heave_rate(t) == pytest.approx(rate, abs=1e-6)
        assert sea.heave_acceleration(t) == pytest.approx(accel, abs=1e-5)


def test_the_swell_is_seeded_and_does_not_repeat():
    assert np.array_equal(record(Sea(MODERATE), 60.0), record(Sea(MODERATE), 60.0))
    other = record(Sea(MODERATE.replaced(wave_seed=2)), 60.0)
    assert not np.allclose(record(Sea(MODERATE), 60.0), other)
    # Jittered frequencies: no lag up to an hour repeats the record.
    heave = record(Sea(MODERATE), 3600.0, 0.5)
    first = heave[:240]
    lags = [np.corrcoef(first, heave[lag:lag + 240])[0, 1] for lag in range(240, 7200 - 240, 4)]
    assert max(lags) < 0.9


def test_calm_water_has_no_heave_and_no_dynamic_pressure():
    sea = Sea(SeaSettings())
    assert sea.calm
    assert sea.heave(12.0) == sea.heave_rate(3.0) == sea.heave_acceleration(1.0) == 0.0
    assert sea.pressure_head(5.0, 2.5) == 2.5


def test_the_dynamic_pressure_decays_with_depth_as_linear_wave_theory_has_it():
    sea = Sea(MODERATE)
    t = max(np.arange(0.0, 60.0, 0.1), key=lambda t: abs(sea.heave(t)))  # a big wave
    z = sea.heave(t)
    # At the mean surface the pressure sees the whole wave; below, exp(-k d) of each component.
    assert sea.dynamic_head(t, 0.0) == pytest.approx(z)
    expected = np.sum(sea.amplitude * np.cos(sea.omega * t + sea.phase)
                      * np.exp(-sea.omega ** 2 / GRAVITY * 3.0))
    assert sea.dynamic_head(t, 3.0) == pytest.approx(expected)
    # A 6 s wave: k = 0.112 /m, so 3 m down it keeps about exp(-0.34) = 71 % of the heave.
    assert 0.6 < sea.dynamic_head(t, 3.0) / z < 0.8
    assert abs(sea.dynamic_head(t, 50.0)) < 0.01 * abs(z)
    # Under a crest, above the mean level, the head is hydrostatic below the surface.
    assert sea.pressure_head(t, -0.1) == pytest.approx(z - 0.1)


def test_the_imu_reads_specific_force_with_noise_and_a_drifting_bias():
    sea = Sea(MODERATE)
    settings = ImuSettings(imu_period=0.05, imu_noise_std=0.01, imu_bias=0.03,
                           imu_bias_walk=1e-3)
    imu = BuoyImu(settings, sea)
    times = np.arange(0.0, 600.0, 0.05)
    readings = np.array([imu.read(t, 0.05 if t else 0.0) for t in times])
    error = readings - np.array([sea.heave_acceleration(t) for t in times]) - GRAVITY
    assert np.std(np.diff(error)) == pytest.approx(0.01 * math.sqrt(2.0), rel=0.1)
    assert error[:200].mean() == pytest.approx(0.03, abs=0.005)
    assert imu.bias != 0.03  # it walked
    quiet = BuoyImu(settings.replaced(imu_noise_std=0.0, imu_bias=0.0, imu_bias_walk=0.0), sea)
    assert quiet.read(7.0, 0.05) == sea.heave_acceleration(7.0) + GRAVITY
    with pytest.raises(ValueError):
        imu.read(1.0, math.nan)


def test_settings_refuse_an_imu_faster_than_200_hz():
    with pytest.raises(SettingsError, match='imu_period'):
        ImuSettings(imu_period=0.001)
    assert ImuSettings(imu_period=0.0).imu_period == 0.0
