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

"""The cast_state message: built by the planner, checked by every reader (no ROS)."""

import json

import pytest

from tether_mpc.core.cast_state import cast_state
from tether_mpc.core.cast_state import cast_state_text
from tether_mpc.core.cast_state import MAX_TEXT_LENGTH
from tether_mpc.core.cast_state import parse_cast_state
from tether_mpc.core.cast_state import PAUSED
from tether_mpc.core.settings import WinchLimits
from tether_mpc.core.trajectory import DONE
from tether_mpc.core.trajectory import HOLDING
from tether_mpc.core.trajectory import MOVING
from tether_mpc.core.trajectory import Trajectory
from tether_mpc.core.trajectory import WAITING

LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=0.5e-3)
# Starts at t = 100 s: 0 -> 2 m in 4 s, hold 3 s; -> 1 m in 2 s, no hold.
PLAN = {'start_depth': 0.0, 'segments': [{'depth': 2.0, 'move_time': 4.0, 'hold_time': 3.0},
                                         {'depth': 1.0, 'move_time': 2.0}]}


@pytest.fixture
def trajectory():
    return Trajectory(PLAN, LIMITS, start_time=100.0)


def round_trip(state):
    return parse_cast_state(cast_state_text(state))


def test_waiting_before_any_plan():
    state = round_trip(cast_state(5.0))
    assert state == {'state': WAITING, 'plan': 0, 'segment': 0, 'segments': 0, 'source': '',
                     'time': 5.0}


@pytest.mark.parametrize('now, phase, segment, depth, hold', [
    (101.0, MOVING, 1, 2.0, (104.0, 107.0)),
    (105.0, HOLDING, 1, 2.0, (104.0, 107.0)),
    (108.0, MOVING, 2, 1.0, (109.0, 109.0)),
    (120.0, DONE, 2, 1.0, (109.0, 109.0)),
])
def test_each_phase_carries_its_segment_and_the_plan_times(trajectory, now, phase, segment,
                                                           depth, hold):
    state = round_trip(cast_state(now, trajectory, plan=3, source='cast_plan'))
    assert (state['state'], state['segment'], state['segments']) == (phase, segment, 2)
    assert (state['plan'], state['source'], state['time']) == (3, 'cast_plan', now)
    assert state['target_depth'] == depth
    assert (state['hold_start'], state['hold_end']) == hold
    assert (state['plan_start'], state['plan_end']) == (100.0, 109.0)


def test_paused_holds_a_depth_and_drops_the_stale_plan_times(trajectory):
    state = round_trip(cast_state(102.0, trajectory, plan=2, source='x', paused_depth=0.7))
    assert state['state'] == PAUSED
    assert (state['segment'], state['target_depth']) == (1, 0.7)
    assert 'plan_end' not in state and 'hold_start' not in state


def test_unknown_fields_are_left_out(trajectory):
    text = json.dumps({**cast_state(101.0, trajectory, plan=1), 'extra': [1, 2]})
    assert 'extra' not in parse_cast_state(text)


def good(trajectory):
    return cast_state(101.0, trajectory, plan=1, source='cast_plan')


@pytest.mark.parametrize('change, reason', [
    ({'state': 'flying'}, 'unknown cast state'),
    ({'state': None}, 'unknown cast state'),
    ({'target_depth': None}, 'target_depth must be a number'),
    ({'target_depth': True}, 'target_depth must be a number'),
    ({'hold_start': '104'}, 'hold_start must be a number'),
    ({'plan_end': float('inf')}, 'plan_end must be finite'),
    ({'time': float('nan')}, 'time must be finite'),
    ({'plan': -1}, 'plan must be a whole number'),
    ({'segment': 1.5}, 'segment must be a whole number'),
    ({'segment': 3}, 'segment <= segments'),
    ({'plan': 0}, 'plan >= 1'),
    ({'source': 7}, 'source must be text'),
    ({'source': 'x' * 201}, 'source must be text'),
    ({'hold_end': 50.0}, 'hold_end <= plan_end'),
])
def test_a_malformed_field_is_refused_with_its_name(trajectory, change, reason):
    text = json.dumps({**good(trajectory), **change})
    with pytest.raises(ValueError, match=reason):
        parse_cast_state(text)


@pytest.mark.parametrize('missing', ['target_depth', 'hold_start', 'hold_end', 'plan_start',
                                     'plan_end', 'time', 'plan', 'segment', 'segments'])
def test_a_moving_state_without_a_field_is_refused(trajectory, missing):
    # The stepper's guard used to crash with KeyError on '{"state": "moving"}'.
    state = good(trajectory)
    del state[missing]
    with pytest.raises(ValueError, match=missing):
        parse_cast_state(json.dumps(state))


@pytest.mark.parametrize('text, reason', [
    ('{"state": "moving"}', 'plan must be'),
    ('not json', 'not JSON'),
    ('[1, 2]', 'JSON object'),
    ('"moving"', 'JSON object'),
    ('{"state": "waiting", "plan": 0, "segment": 0, "segments": 0, "time": NaN}',
     'time must be finite'),
    ('[' * 100000 + ']' * 100000, 'too long'),
    ('{"state": "waiting", "pad": "' + 'x' * MAX_TEXT_LENGTH + '"}', 'too long'),
    ('[' * 2000 + ']' * 2000, 'not JSON'),  # deeper than json's recursion limit
])
def test_hostile_text_is_refused(text, reason):
    with pytest.raises(ValueError, match=reason):
        parse_cast_state(text)


def test_non_text_is_refused():
    with pytest.raises(ValueError, match='text'):
        parse_cast_state(b'{}')


SETTLE_PLAN = {'start_depth': 0.0, 'segments': [
    {'depth': 2.0, 'move_time': 4.0, 'hold_time': 30.0,
     'settle': {'tolerance': 0.05, 'time': 2.0}},
    {'depth': 1.0, 'move_time': 2.0}]}


def test_a_settle_hold_carries_its_rule_and_whether_it_settled():
    trajectory = Trajectory(SETTLE_PLAN, LIMITS, start_time=100.0)
    for now, phase in ((101.0, MOVING), (105.0, HOLDING)):
        state = round_trip(cast_state(now, trajectory, plan=1, source='cast_plan'))
        assert state['state'] == phase
        assert (state['settle_tolerance'], state['settle_time'], state['settled']) == (
            0.05, 2.0, False)
    ended = trajectory.end_hold(107.0)  # settled: 27 s saved
    state = round_trip(cast_state(106.5, ended, plan=1, source='cast_plan'))
    assert state['settled'] and (state['hold_end'], state['plan_end']) == (107.0, 109.0)
    # The next segment has no rule: the old fields, as before; a paused state has none.
    assert 'settled' not in round_trip(cast_state(108.0, ended, plan=1))
    assert 'settle_time' not in round_trip(cast_state(105.0, trajectory, plan=1,
                                                      paused_depth=2.0))
    assert len(cast_state_text(state)) < MAX_TEXT_LENGTH // 8


@pytest.mark.parametrize('change, reason', [
    ({'settled': 'yes'}, 'settled must be true or false'),
    ({'settle_time': 0.0}, 'settle_time must be positive'),
    ({'settle_tolerance': -1.0}, 'settle_tolerance must be positive'),
    ({'settle_tolerance': float('nan')}, 'settle_tolerance must be finite'),
    ({'settle_time': None}, 'settle_time must be a number'),
])
def test_malformed_settle_fields_are_refused(change, reason):
    trajectory = Trajectory(SETTLE_PLAN, LIMITS, start_time=100.0)
    text = json.dumps({**cast_state(105.0, trajectory, plan=1), **change})
    with pytest.raises(ValueError, match=reason):
        parse_cast_state(text)
    state = cast_state(105.0, trajectory, plan=1)
    del state['settled']
    with pytest.raises(ValueError, match='come together'):
        parse_cast_state(json.dumps(state))
