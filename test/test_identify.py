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


"""Identification of the winch plant from an open-loop record (no ROS)."""

import math

import numpy as np
import pytest
from tether_mpc.core.plant import PlantSettings
from tether_mpc.core.plant import WinchPlant
from tether_mpc.core.settings import WinchLimits
from tether_mpc.tools.identify import identify
from tether_mpc.tools.identify import lagged_travel


def _open_loop(gain, lag, noise, profile, period=0.05, seed=3):
    settings = PlantSettings(gain=gain, lag=lag, noise_std=noise, seed=seed)
    plant = WinchPlant(settings, WinchLimits(max_pulse_accel=1.0e6), period)
    rates = np.concatenate([np.full(int(round(seconds / period)), rate)
                            for rate, seconds in [(0.0, 1.0)] + profile])  # at rest first
    depth = [plant.measured_depth]
    for rate in rates:
        depth.append(plant.step(rate, period))
    time = period * np.arange(rates.size + 1)
    return time, np.array(depth), np.append(rates, 0.0)


PROFILE = [(600, 2.0), (0, 1.0), (-600, 2.0), (0, 1.0), (1200, 1.5), (0, 1.0), (-1200, 1.5),
           (0, 1.0)]


@pytest.mark.parametrize('lag', [0.0, 0.3])
def test_identify_recovers_a_known_plant_within_its_stated_uncertainty(lag):
    time, depth, rate = _open_loop(1.0e-4, lag, 0.005, PROFILE)
    result = identify(time, depth + 2.0, rate)  # starting 2 m down changes nothing
    assert result.gain == pytest.approx(1.0e-4, rel=0.02)
    assert abs(result.gain - 1.0e-4) < 4.0 * result.gain_std
    assert result.lag == pytest.approx(lag, abs=0.05)
    assert result.noise_std == pytest.approx(0.005, rel=0.25)
    assert result.warnings == []
    text = result.parameters_text('test')
    assert "'/**/dmc_controller':" in text and 'model_gain: 0.0001' in text


def test_identify_warns_when_the_data_cannot_support_a_fit():
    time, depth, rate = _open_loop(1.0e-4, 0.0, 0.05, [(50, 3.0)])
    result = identify(time, depth, rate)  # one slow start and stop in a lot of noise
    assert any('gain is not well determined' in w for w in result.warnings)
    assert any('lag is not well determined' in w for w in result.warnings)
    result = identify(time[:-1], depth[:-1], rate[:-1])  # the start alone
    assert any('lag cannot be told apart' in w for w in result.warnings)
    with pytest.raises(ValueError, match='at least 20'):
        identify(time[:10], depth[:10], rate[:10])


def test_a_record_that_starts_in_motion_is_fitted_from_its_first_rest():
    # A recorder that joined late: the first 1.5 s at 600 Hz missing, the lag state unknown.
    time, depth, rate = _open_loop(1.0e-4, 0.3, 0.005, PROFILE)
    late = time >= 2.5
    result = identify(time[late], depth[late], rate[late])
    assert result.gain == pytest.approx(1.0e-4, rel=0.02)
    assert result.lag == pytest.approx(0.3, abs=0.05)
    assert result.warnings == ['the record starts with the motor running: its first 1.45 s '
                               'are left out']
    with pytest.raises(ValueError, match='never stops'):
        identify(time[30:50], depth[30:50], rate[30:50])


def test_lagged_travel_is_the_integral_of_a_first_order_lag():
    time = np.linspace(0.0, 5.0, 501)
    travel = lagged_travel(time, np.full(501, 100.0), 0.5)
    exact = 100.0 * (time - 0.5 * (1.0 - np.exp(-time / 0.5)))
    assert np.allclose(travel, exact, atol=1e-9)
    assert lagged_travel(time, np.full(501, 100.0), 0.0)[-1] == pytest.approx(500.0)
    assert math.isclose(travel[0], 0.0)


def test_identified_parameters_stay_inside_the_controllers_ranges(tmp_path):
    from tether_mpc.core.dmc import DmcSettings
    from tether_mpc.tools.identify import Identification
    from tether_mpc.io.params import collect_parameters
    from tether_mpc.io.params import node_settings
    path = tmp_path / 'identified.yaml'
    for noise in (0.0, 0.3):  # a perfect fit; a record far noisier than the estimator allows
        result = Identification(1.0e-4, 1e-6, 0.1, 0.01, noise, 500, [])
        path.write_text(result.parameters_text('test'))
        merged = collect_parameters([path])
        settings = node_settings(merged, 'dmc_controller')[DmcSettings]
        assert settings.noise_std == min(max(noise, 1e-6), 0.05)
    assert '# warning: noise_std 0.3 m limited to its range' in path.read_text()
