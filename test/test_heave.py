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


"""The heave estimator from the buoy IMU, its prediction and the compensation (no ROS)."""

import math

import numpy as np
import pytest

from tether_mpc.core.heave import HeaveCompensator
from tether_mpc.core.heave import HeaveSettings
from tether_mpc.core.heave import prediction_weights
from tether_mpc.core.heave import WaveModel
from tether_mpc.core.sea import BuoyImu
from tether_mpc.core.sea import GRAVITY
from tether_mpc.core.sea import ImuSettings
from tether_mpc.core.sea import Sea
from tether_mpc.core.sea import SeaSettings
from tether_mpc.core.settings import SettingsError

DT = 0.05


def run(sea, settings=HeaveSettings(), imu=ImuSettings(imu_period=DT), duration=180.0,
        settle=60.0):
    """Feed the IMU of ``sea`` into a WaveModel; return its errors against the true heave."""
    model = WaveModel(settings)
    reader = BuoyImu(imu, sea)
    rows = []
    for i in range(int(duration / DT)):
        t = i * DT
        model.step(reader.read(t, DT if i else 0.0), DT if i else 0.0)
        if t >= settle:
            rows.append((model.heave() - sea.heave(t), model.heave_rate - sea.heave_rate(t),
                         model.heave(1.0) - sea.heave(t + 1.0),
                         model.dynamic_head(3.0) - sea.dynamic_head(t, 3.0), sea.heave(t),
                         sea.heave_rate(t)))
    errors = np.array(rows)
    return model, reader, np.sqrt(np.mean(errors ** 2, axis=0))


@pytest.mark.parametrize('height, period', [(0.5, 6.0), (1.0, 8.0)])
def test_the_heave_follows_the_plants_true_heave_from_acceleration_alone(height, period):
    model, imu, (heave, rate, ahead, dynamic, size, speed) = run(
        Sea(SeaSettings(wave_height=height, wave_period=period)))
    # MRU class (a ship's MRU: 5 cm or 5 %): measured 9 % and 5 % of the heave here.
    assert heave < 0.12 * size
    assert rate < 0.03 * speed
    # One second ahead the swell is still predicted to within a quarter of its size.
    assert ahead < 0.25 * size
    # The wave's pressure 3 m down, from the fitted components' wavenumbers.
    assert dynamic < 0.1 * size
    # The accelerometer's bias is found, not integrated into the heave.
    assert model.bias == pytest.approx(imu.bias, abs=2e-3)


def test_a_large_bias_does_not_make_the_heave_drift():
    imu = ImuSettings(imu_period=DT, imu_bias=0.2, imu_bias_walk=1e-4)
    model, reader, errors = run(Sea(SeaSettings(wave_height=0.5, wave_period=6.0)), imu=imu,
                                duration=240.0)
    # Integrated twice, 0.2 m/s^2 would be 0.1 t^2 m: 5.8 km by the end.
    assert errors[0] < 0.15 * errors[4]
    assert model.bias == pytest.approx(reader.bias, abs=3e-3)


def test_a_pure_swell_between_two_oscillators_is_followed_and_predicted():
    model = WaveModel(HeaveSettings())
    omega = 0.5 * (model.omega[20] + model.omega[21])
    errors = []
    for i in range(3000):
        t = i * DT
        model.step(GRAVITY - 0.1 * omega ** 2 * math.cos(omega * t), DT if i else 0.0)
        if t > 60.0:
            errors.append((model.heave() - 0.1 * math.cos(omega * t),
                           model.heave(1.0) - 0.1 * math.cos(omega * (t + 1.0))))
    now, ahead = np.sqrt(np.mean(np.square(errors), axis=0))
    assert now < 0.01 and ahead < 0.02


def test_the_model_is_ready_after_its_warmup_and_refuses_bad_samples():
    model = WaveModel(HeaveSettings(heave_warmup=1.0))
    assert not model.ready
    for i in range(21):
        model.step(GRAVITY, DT if i else 0.0)
    assert model.ready
    state = model.state.copy()
    for sample, dt in ((math.nan, DT), (GRAVITY + 100.0, DT), (GRAVITY, -1.0),
                       (GRAVITY, math.inf)):
        with pytest.raises(ValueError):
            model.step(sample, dt)
    assert np.array_equal(model.state, state)
    # At rest it reads no heave at all.
    assert model.heave() == pytest.approx(0.0, abs=1e-9)


def test_the_prediction_is_taken_whole_then_fades_to_the_mean_surface():
    settings = HeaveSettings(heave_prediction_time=1.0)
    weights = prediction_weights(settings, [0.5, 1.0, 1.5, 2.0, 3.0])
    assert list(weights) == pytest.approx([1.0, 1.0, 0.5, 0.0, 0.0])
    assert not prediction_weights(settings.replaced(heave_prediction_time=0.0), [0.1]).any()


def test_the_compensator_recovers_the_cable_depth_and_rides_the_heave():
    sea = Sea(SeaSettings(wave_height=0.5, wave_period=6.0))
    compensator = HeaveCompensator(HeaveSettings(), DT, 40)
    imu = BuoyImu(ImuSettings(imu_period=DT, imu_noise_std=0.0), sea)
    cable, errors = 3.0, []
    for i in range(2400):
        t = i * DT
        compensator.step(imu.read(t, DT if i else 0.0), DT if i else 0.0)
        depth = cable - sea.heave(t)
        measured = sea.pressure_head(t, depth)
        if t > 60.0:
            errors.append((compensator.cable_depth(measured) - cable, measured - cable,
                           sea.heave(t)))
    errors = np.sqrt(np.mean(np.square(errors), axis=0))
    # The pressure sees only 1 - exp(-k d) of the heave; the compensator puts the rest back.
    assert errors[0] < 0.15 * errors[1]
    assert errors[1] < 0.45 * errors[2]
    reference = compensator.reference(np.full(40, 2.0))
    ahead = compensator.model.heave(DT * np.arange(1, 41))
    assert reference[:20] == pytest.approx(2.0 + ahead[:20])
    assert reference[-1] == pytest.approx(2.0)


def test_settings_refuse_an_empty_band():
    with pytest.raises(SettingsError, match='heave_max_period'):
        HeaveSettings(heave_min_period=10.0, heave_max_period=5.0)
