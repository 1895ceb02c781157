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

"""The safety layer between the controller and the motor (no ROS)."""

import pytest
from tether_mpc.core.safety import BOTTOM
from tether_mpc.core.safety import NO_DEPTH
from tether_mpc.core.safety import OPERATOR
from tether_mpc.core.safety import OVERRUN
from tether_mpc.core.safety import SafetyGuard
from tether_mpc.core.safety import SafetySettings
from tether_mpc.core.safety import STALL
from tether_mpc.core.safety import SURFACE
from tether_mpc.core.settings import DepthEnvelope
from tether_mpc.core.settings import SettingsError

PERIOD = 0.05
DEPTH_PER_PULSE = 0.5e-3


def guard(**settings):
    return SafetyGuard(SafetySettings(**settings), DepthEnvelope(max_depth=10.0,
                                                                 surface_margin=0.0),
                       DEPTH_PER_PULSE)


def run(safety, seconds, rate, depth_of, start=0.0):
    """Command ``rate`` for a while, depth given by ``depth_of(t)``; return the last result."""
    t = start
    result = None
    while t < start + seconds:
        safety.depth(t, depth_of(t))
        result = safety.limit(t, rate)
        safety.applied(result[0], PERIOD)
        t += PERIOD
    return result


def test_commands_inside_the_envelope_pass_and_the_envelope_blocks_its_edges():
    safety = guard()
    safety.depth(0.0, 5.0)
    assert safety.limit(0.0, 800.0) == (800.0, None)
    safety.depth(0.1, 10.0)
    assert safety.limit(0.1, 800.0) == (0.0, BOTTOM)
    assert safety.limit(0.1, -800.0) == (-800.0, None)  # back up is allowed
    safety.depth(0.2, -0.01)
    assert safety.limit(0.2, -500.0) == (0.0, SURFACE)
    assert safety.limit(0.2, 500.0) == (500.0, None)


def test_no_depth_or_stale_depth_stops_until_it_returns():
    safety = guard(depth_timeout=0.5)
    assert safety.limit(0.0, 500.0) == (0.0, NO_DEPTH)
    safety.depth(1.0, 3.0)
    assert safety.limit(1.2, 500.0) == (500.0, None)
    assert safety.limit(1.6, 500.0) == (0.0, NO_DEPTH)
    safety.depth(1.7, 3.0)
    assert safety.limit(1.7, 500.0) == (500.0, None)


def test_the_operator_stop_overrides_everything_until_released():
    safety = guard()
    safety.depth(0.0, 5.0)
    safety.operator_stop(True)
    assert safety.limit(0.0, -300.0) == (0.0, OPERATOR)
    safety.depth(0.1, 5.0)
    assert safety.limit(0.1, 300.0) == (0.0, OPERATOR)
    safety.operator_stop(False)
    assert safety.limit(0.1, 300.0) == (300.0, None)


def test_a_payload_held_fast_is_a_stall_that_latches_until_released():
    safety = guard(stall_time=2.0, stall_travel=0.1, stall_fraction=0.3)
    # Paying out 1000 Hz (0.5 m/s) while the depth stays at 3 m: held fast.
    rate, reason = run(safety, 3.0, 1000.0, lambda t: 3.0)
    assert (rate, reason) == (0.0, STALL)
    assert run(safety, 1.0, 1000.0, lambda t: 3.0, start=3.0) == (0.0, STALL)
    safety.operator_stop(False)  # the operator releases it
    assert safety.limit(4.0, 100.0) == (100.0, None)


def test_a_payload_that_follows_is_no_stall_even_with_a_cross_current_or_a_reversal():
    safety = guard()
    # 50 degrees off vertical: depth moves cos(50) = 0.64 of the cable.
    assert run(safety, 4.0, 1000.0, lambda t: 1.0 + 0.64 * 0.5 * t)[1] is None
    safety = guard()
    # Down then up at full speed inside one window: net travel small, no stall judged.

    def reversing(t):
        return 2.0 + 0.5 * (t if t < 1.0 else 2.0 - t)
    assert run(safety, 1.0, 1000.0, reversing)[1] is None
    assert run(safety, 1.0, -1000.0, reversing, start=1.0)[1] is None


def test_a_move_that_overruns_its_plan_stops_the_motor():
    safety = guard(overrun_time=5.0, overrun_tolerance=0.2)
    safety.plan(6.0, 10.0)  # planned to arrive at 6 m at t = 10 s
    safety.depth(14.0, 5.0)
    assert safety.limit(14.0, 800.0) == (800.0, None)  # late, but within overrun_time
    safety.depth(15.5, 5.0)
    assert safety.limit(15.5, 800.0) == (0.0, OVERRUN)
    safety.operator_stop(False)
    safety.plan(None, None)
    assert safety.limit(15.6, 800.0) == (800.0, None)


def test_the_envelope_is_validated():
    with pytest.raises(SettingsError, match='surface_margin'):
        DepthEnvelope(max_depth=1.0, surface_margin=2.0)
