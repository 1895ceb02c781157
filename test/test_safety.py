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

import json
import math

import numpy as np
import pytest
from tether_mpc.core.safety import BOTTOM
from tether_mpc.core.safety import CABLE
from tether_mpc.core.safety import CABLE_IN
from tether_mpc.core.safety import CABLE_UNKNOWN
from tether_mpc.core.safety import check_depth
from tether_mpc.core.safety import check_preview
from tether_mpc.core.safety import contested_reason
from tether_mpc.core.safety import MAX_PREVIEW_LENGTH
from tether_mpc.core.safety import NO_DEPTH
from tether_mpc.core.safety import OPERATOR
from tether_mpc.core.safety import OVERRUN
from tether_mpc.core.safety import parse_safety
from tether_mpc.core.safety import safety_state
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


@pytest.mark.parametrize('delay', [0.1, 0.25, 0.4])
def test_a_turn_read_late_is_no_stall_and_a_payload_held_after_it_still_is(delay):
    # The depth read `delay` s late (a loaded computer) around a turn at full speed: before,
    # a window centred on the turn moved 0 m against 0.1 m expected and latched a stall.
    for turn in (0.6, 1.0, 1.4, 1.8, 2.2):
        safety = guard()

        def late(t):
            t = max(0.0, t - delay)
            return 2.0 + 0.5 * (t if t < turn else 2.0 * turn - t)
        assert run(safety, turn, 1000.0, late)[1] is None, turn
        assert run(safety, 3.0, -1000.0, late, start=turn)[1] is None, turn
    # Held fast right after a turn: caught once the window has no turn in it.
    safety = guard()
    assert run(safety, 1.0, 1000.0, lambda t: 2.0 + 0.5 * t)[1] is None
    assert run(safety, 3.0, -1000.0, lambda t: 2.5, start=1.0) == (0.0, STALL)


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


def test_a_wrong_depth_cannot_move_the_cable_out_limit():
    # A false tare at 1.8 m: the depth reads 1.8 m short all the way down.
    safety = SafetyGuard(SafetySettings(max_cable_out=10.5),
                         DepthEnvelope(max_depth=10.0, surface_margin=0.0), DEPTH_PER_PULSE,
                         cable_per_pulse=DEPTH_PER_PULSE, initial_cable_out=1.8)
    t, true_depth = 0.0, 1.8
    while t < 60.0:
        safety.depth(t, true_depth - 1.8)
        rate, reason = safety.limit(t, 1500.0)
        safety.applied(rate, PERIOD)
        true_depth += rate * DEPTH_PER_PULSE * PERIOD
        t += PERIOD
        if reason is not None:
            break
    assert reason == CABLE and safety.holding == (CABLE,)
    assert safety.cable_out == pytest.approx(true_depth)
    # Held within one step of the limit, though the depth reads 1.8 m less.
    assert 10.5 - 1e-9 <= true_depth <= 10.5 + 1500.0 * DEPTH_PER_PULSE * PERIOD
    assert not safety.stopped  # one way only: reeling in is free
    assert safety.limit(t, -800.0) == (-800.0, None)
    safety.applied(-800.0, 1.0)
    safety.depth(t + 1.0, true_depth - 1.8 - 0.4)
    assert safety.limit(t + 1.0, 800.0) == (800.0, None)


def test_the_cable_out_limit_defaults_to_max_depth_and_holds_without_depth():
    safety = guard()
    assert safety.max_cable_out == 10.0
    safety.applied(1000.0, 10.0 / (1000.0 * DEPTH_PER_PULSE))
    assert safety.limit(0.0, 100.0) == (0.0, CABLE)
    assert safety.holding == (CABLE, NO_DEPTH)


def test_a_release_clears_every_latch_says_which_and_waits_for_a_fresh_plan():
    safety = guard(overrun_time=1.0, stall_time=2.0)
    safety.plan(6.0, 1.0)
    rate, reason = run(safety, 3.0, 1000.0, lambda t: 3.0)  # held fast, and late
    assert reason == STALL and safety.latches == [STALL, OVERRUN]
    safety.operator_stop(True)
    assert safety.limit(3.0, 1000.0) == (0.0, STALL) and safety.stopped
    assert safety.holding == (STALL, OVERRUN, OPERATOR)
    assert safety.operator_stop(False) == [STALL, OVERRUN, OPERATOR]
    # Free at once: the old plan's arrival is long past, but it is no longer the plan.
    following = run(safety, 1.0, 1000.0, lambda t: 3.0 + 0.5 * (t - 3.0), start=3.0)
    assert following == (1000.0, None)
    assert safety.latches == [] and not safety.stopped
    safety.plan(6.0, 2.0)  # a fresh plan, late already: it is checked again
    safety.depth(4.05, 3.5)
    assert safety.limit(4.05, 1000.0) == (0.0, OVERRUN)
    assert safety.operator_stop(False) == [OVERRUN]
    assert safety.operator_stop(False) == []


def test_a_release_restarts_the_stall_window():
    safety = guard(stall_time=2.0)
    run(safety, 1.5, 1000.0, lambda t: 3.0)  # 1.5 s of pulses the depth did not follow
    safety.operator_stop(True)
    safety.operator_stop(False)
    # Following now: the pulses sent before the release are not judged against it.
    assert run(safety, 1.0, 1000.0, lambda t: 3.0 + 0.5 * (t - 1.5), start=1.5)[1] is None


def test_a_contested_input_holds_both_ways_until_it_ends():
    safety = guard()
    safety.depth(0.0, 5.0)
    reason = contested_reason({'/b/depth': ['/b/depth_sensor', '/x/intruder'],
                               '/b/winch/cmd_vel': ['/b/dmc_controller']})
    assert reason == 'more than one publisher of /b/depth (/b/depth_sensor, /x/intruder)'
    safety.contest(reason)
    assert safety.limit(0.0, -500.0) == (0.0, reason) and safety.stopped
    safety.contest(contested_reason({'/b/depth': ['/b/depth_sensor']}))
    assert safety.limit(0.0, -500.0) == (-500.0, None) and not safety.stopped


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf, 1e300, -1e300, -25.0, True])
def test_an_implausible_depth_is_refused(value):
    with pytest.raises(ValueError, match='depth'):
        check_depth(value)


def test_a_plausible_depth_passes():
    assert check_depth(-0.02) == -0.02 and check_depth(10.4) == 10.4


ENVELOPE = DepthEnvelope(max_depth=10.0, surface_margin=0.0)


@pytest.mark.parametrize('values, spacing, reason', [
    ([1.0, math.nan, 1.0], 0.05, 'finite'),
    ([1.0, 1e300], 0.05, 'outside'),
    ([1.0, 10.6], 0.05, 'outside'),
    ([-0.6, 1.0], 0.05, 'outside'),
    ([1.0], 0.05, 'setpoints'),
    ([1.0, 1.0], math.inf, 'spacing'),
    ([1.0, 1.0], 1e-9, 'spacing'),
])
def test_a_bad_setpoint_preview_is_refused(values, spacing, reason):
    with pytest.raises(ValueError, match=reason):
        check_preview(values, spacing, ENVELOPE)


def test_an_absurdly_long_preview_is_refused_and_a_good_one_passes():
    with pytest.raises(ValueError, match='setpoints'):
        check_preview(np.ones(MAX_PREVIEW_LENGTH + 1), 0.05, ENVELOPE)
    values = check_preview([0.0, 5.0, 10.0], 0.05, ENVELOPE)
    assert values.tolist() == [0.0, 5.0, 10.0]


def test_a_cable_out_not_known_holds_paying_out_only_and_the_limit_counts_from_the_new_base():
    safety = guard(max_cable_out=6.0)
    safety.applied(1000.0, 1.0)  # 0.5 m counted before the restart is taken
    safety.set_cable_out(4.0, known=False)
    assert safety.cable_out == pytest.approx(4.0)
    safety.depth(0.0, 3.0)
    assert safety.limit(0.0, 500.0) == (0.0, CABLE_UNKNOWN)
    assert safety.holding == (CABLE_UNKNOWN,) and not safety.stopped
    assert safety.limit(0.0, -500.0) == (-500.0, None)  # reeling in stays allowed
    safety.set_cable_out(5.8)
    assert safety.limit(0.0, 500.0) == (500.0, None)
    safety.applied(500.0, 0.8)  # +0.2 m: past max_cable_out from the new count
    assert safety.cable_out == pytest.approx(6.0)
    assert safety.limit(0.1, 500.0) == (0.0, CABLE)


def test_the_safety_state_the_stepper_sends_is_what_every_reader_takes():
    sent = safety_state(OPERATOR, True, (OPERATOR, CABLE), True, released=[])
    assert parse_safety(json.dumps(sent)) == {'state': OPERATOR, 'latched': True,
                                              'stopped': True, 'holds': [OPERATOR, CABLE]}
    assert safety_state(None, False, (), False)['state'] == 'ok'
    # The older, shorter form (a planner's test publishes it) still reads: stopped as latched.
    assert parse_safety('{"state": "stall or slack", "latched": true}')['stopped'] is True


@pytest.mark.parametrize('text, reason', [
    ('{"latched": "yes", "state": "ok"}', 'latched must be true or false'),
    ('{"state": 1, "latched": true}', 'state text'),
    ('{"state": "ok", "latched": false, "stopped": 0}', 'stopped must be true or false'),
    ('{"state": "ok", "latched": false, "holds": "all"}', 'holds must be a list of text'),
    ('[' * 5000, 'too long'),
    ('[1, 2]', 'must be a JSON object'),
    ('{"state": ', 'not JSON'),
])
def test_a_malformed_safety_state_is_refused_with_the_reason(text, reason):
    with pytest.raises(ValueError, match=reason):
        parse_safety(text)


def test_no_reeling_in_past_the_surface_when_the_count_and_the_depth_both_say_it_is_there():
    safety = guard()
    safety.depth(0.0, 0.004)  # at the surface (noise), no cable out by the count
    assert safety.limit(0.0, -300.0) == (0.0, CABLE_IN)
    assert safety.limit(0.0, 300.0) == (300.0, None)  # paying out is free
    # Without a kept count a start with the payload at depth counts 0: it still comes up.
    safety.depth(0.1, 4.0)
    assert safety.limit(0.1, -300.0) == (-300.0, None)
    # Paid out 0.5 m: reeling in that back is allowed, then held at the count's surface.
    safety = guard()
    safety.depth(0.0, 0.0)
    safety.applied(1000.0, 1.0)
    safety.depth(1.0, 0.5)
    assert safety.limit(1.0, -500.0) == (-500.0, None)
    safety.applied(-500.0, 1.0)
    safety.depth(2.0, 0.25)
    assert safety.cable_out == pytest.approx(0.25) and safety.limit(2.0, -500.0)[1] is None
    safety.applied(-500.0, 1.0)
    safety.depth(3.0, 0.006)
    assert safety.cable_out == pytest.approx(0.0) and safety.limit(3.0, -500.0) == (0.0, CABLE_IN)
