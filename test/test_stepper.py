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


"""The stepper's pulse-rate limiter and the speed / pulse-rate conversion (signs)."""

import pytest

from tether_mpc.core.settings import WinchLimits
from tether_mpc.core.stepper import pulse_rate_to_speed
from tether_mpc.core.stepper import PulseLimiter
from tether_mpc.core.stepper import speed_to_pulse_rate

LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=1e-4)


def test_limiter_slews_clips_and_stops_on_nan():
    limiter = PulseLimiter(LIMITS)
    assert limiter.step(1000.0, 0.1) == 600.0
    assert limiter.step(1e9, 1.0) == 1500.0
    assert limiter.step(float('nan'), 0.1) == 900.0  # ramping toward stop
    assert limiter.stop() == 0.0


def test_speed_and_pulse_rate_signs():
    # Positive speed is up (REP-103); positive pulse rate pays out (down).
    assert speed_to_pulse_rate(-0.1, LIMITS.depth_per_pulse) == pytest.approx(1000.0)
    assert pulse_rate_to_speed(1000.0, LIMITS.depth_per_pulse) == pytest.approx(-0.1)
