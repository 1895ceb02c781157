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


"""Run metrics against hand-computed values."""

import pytest

from tether_mpc.core.metrics import summarize


def test_metrics_by_hand():
    time = [0.0, 1.0, 2.0, 3.0]
    setpoint = [0.0, 1.0, 1.0, 1.0]
    measured = [0.1, 0.9, 1.0, 1.2]
    true_depth = [0.0, 1.0, 1.1, 1.0]
    rate = [1000.0, 1500.0, 0.0, -500.0]
    summary = summarize(time, setpoint, measured, rate, 1500.0, true_depth,
                        hold_mask=[False, False, True, True])
    assert summary['mse_m2'] == pytest.approx((0.01 + 0.01 + 0.0 + 0.04) / 4)
    assert summary['true_mse_m2'] == pytest.approx(0.01 / 4)
    assert summary['rmse_m'] == pytest.approx(0.05)
    assert summary['max_abs_error_m'] == pytest.approx(0.1)
    assert summary['hold_rmse_m'] == pytest.approx((0.01 / 2) ** 0.5)
    assert summary['pulses'] == pytest.approx(3000.0)  # 1 s each at |1000|, |1500|, 0, |500|
    assert summary['pulse_rate_tv_hz'] == pytest.approx(1000 + 500 + 1500 + 500)
    assert summary['max_abs_pulse_rate_hz'] == 1500.0
    assert summary['time_at_limit_s'] == pytest.approx(1.0)
    assert summary['samples'] == 4 and summary['duration_s'] == pytest.approx(4.0)


def test_mismatched_arrays_are_refused():
    with pytest.raises(ValueError, match='one length'):
        summarize([0.0, 1.0], [0.0], [0.0, 1.0], [0.0, 0.0], 1500.0)
