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


"""Step-response models and the dynamic matrix, against hand-derived values (no ROS)."""

import numpy as np
import pytest

from tether_mpc.core.step_response import consecutive_move_times
from tether_mpc.core.step_response import dynamic_matrix
from tether_mpc.core.step_response import geometric_move_times
from tether_mpc.core.step_response import StepResponse


def test_integrator_step_response_is_a_ramp_of_gain_times_period():
    model = StepResponse.from_transfer_function(0.5e-3, 0.1, 5)
    assert model.coefficients == pytest.approx([5e-5, 1e-4, 1.5e-4, 2e-4, 2.5e-4])
    assert model.integrating


def test_lagged_integrator_matches_the_continuous_response():
    gain, lag, period = 1e-4, 0.2, 0.05
    model = StepResponse.from_transfer_function(gain, period, 40, lag)
    t = period * np.arange(1, 41)
    assert model.coefficients == pytest.approx(gain * (t - lag * (1 - np.exp(-t / lag))))


def test_a_delayed_integrator_is_the_undelayed_one_shifted_by_the_delay():
    gain, lag, period, delay = 1e-4, 0.2, 0.05, 0.06
    model = StepResponse.from_transfer_function(gain, period, 40, lag, delay)
    t = np.maximum(period * np.arange(1, 41) - delay, 0.0)
    assert model.coefficients == pytest.approx(gain * (t - lag * (1 - np.exp(-t / lag))))
    assert model.coefficients[0] == 0.0  # nothing shows in the first period
    # A delay of whole periods shifts the samples by as many.
    shifted = StepResponse.from_transfer_function(gain, period, 40, lag, 2 * period)
    plain = StepResponse.from_transfer_function(gain, period, 40, lag)
    assert shifted.coefficients[2:] == pytest.approx(plain.coefficients[:-2])
    # Past the delay and the lag the ramp has the undelayed slope: the depth per pulse.
    assert np.diff(model.coefficients)[-1] == pytest.approx(gain * period, rel=1e-3)
    for bad in (-0.01, float('nan')):
        with pytest.raises(ValueError, match='delay must be a non-negative'):
            StepResponse.from_transfer_function(gain, period, 40, lag, bad)


def test_integrating_response_continues_the_ramp_past_n():
    model = StepResponse.from_transfer_function(1e-4, 0.05, 10)
    extended = model.extended(30)
    assert extended == pytest.approx(1e-4 * 0.05 * np.arange(1, 31))
    settling = StepResponse([0.5, 0.9, 1.0], 0.1, integrating=False)
    assert settling.extended(5) == pytest.approx([0.5, 0.9, 1.0, 1.0, 1.0])


def test_dynamic_matrix_layout_is_lower_triangular_toeplitz():
    model = StepResponse([1.0, 2.0, 3.0, 4.0], 0.1)
    a = dynamic_matrix(model, 4, consecutive_move_times(3))
    assert a.tolist() == [[1, 0, 0], [2, 1, 0], [3, 2, 1], [4, 3, 2]]


def test_blocked_dynamic_matrix_starts_each_column_at_its_move():
    model = StepResponse([1.0, 2.0, 3.0, 4.0, 5.0], 0.1)
    a = dynamic_matrix(model, 5, [0, 3])
    assert a.tolist() == [[1, 0], [2, 0], [3, 0], [4, 1], [5, 2]]


def test_geometric_move_times_start_consecutive_and_reach_far():
    times = geometric_move_times(150, 15)
    assert times[0] == 0 and times[1] == 1 and np.all(np.diff(times) > 0)
    assert 100 <= times[-1] < 150
    assert geometric_move_times(10, 10).tolist() == list(range(10))


def test_samples_give_the_step_response_per_hz():
    depth = [2.0, 2.1, 2.2, 2.3]
    model = StepResponse.from_samples(depth, 200.0, 0.1)
    assert model.coefficients == pytest.approx([0.1 / 200, 0.2 / 200, 0.3 / 200])


@pytest.mark.parametrize('call', [
    lambda: StepResponse.from_transfer_function(0.0, 0.1, 10),
    lambda: StepResponse.from_transfer_function(1e-4, 0.1, 1),
    lambda: StepResponse.from_transfer_function(1e-4, 0.1, 10, lag=-1.0),
    lambda: StepResponse([1.0, float('nan')], 0.1),
    lambda: StepResponse([1.0, 2.0], 0.0),
    lambda: StepResponse.from_samples([0.0, 1.0, 2.0], 0.0, 0.1),
    lambda: dynamic_matrix(StepResponse([1.0, 2.0], 0.1), 2, [0, 2]),
    lambda: dynamic_matrix(StepResponse([1.0, 2.0], 0.1), 2, [1]),
])
def test_bad_models_are_refused(call):
    with pytest.raises(ValueError):
        call()
