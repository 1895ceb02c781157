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

"""Runs rebuilt from messages: the planner's steady clock against the records' clock."""

import pytest

from tether_mpc.io.runs import PlanTracker


def _state(state, now, plan=1, **times):
    return {'state': state, 'plan': plan, 'time': now, **times}


def test_plan_times_are_put_on_the_records_clock_by_the_promptest_state():
    # The planner's steady clock reads 100 s when the recorder's system clock reads 1e9 s.
    offset = 1e9 - 100.0
    tracker = PlanTracker()
    times = {'plan_start': 101.0, 'plan_end': 111.0, 'hold_start': 105.0, 'hold_end': 108.0,
             'target_depth': 1.0}
    tracker.update(_state('moving', 101.0, **times), 101.0 + offset + 0.004)
    tracker.update(_state('holding', 105.0, **times), 105.0 + offset + 0.001)
    tracker.update(_state('done', 111.0, **times), 111.0 + offset + 0.250)  # a late one
    assert tracker.offset == pytest.approx(offset + 0.001)
    start, end = tracker.span()
    assert start == pytest.approx(1e9 + 1.001) and end == pytest.approx(1e9 + 11.001)
    assert tracker.hold_intervals() == [pytest.approx((1e9 + 5.001, 1e9 + 8.001))]


def test_a_hold_that_settles_early_keeps_only_its_new_end():
    tracker = PlanTracker()
    times = {'plan_start': 0.0, 'plan_end': 40.0, 'hold_start': 5.0, 'hold_end': 35.0,
             'target_depth': 1.0}
    tracker.update(_state('holding', 5.0, **times), 5.0)
    # Settled at 8 s: the same hold republished with its end, and the plan's, 27 s earlier.
    tracker.update(_state('holding', 8.0, **dict(times, hold_end=8.0, plan_end=13.0)), 8.0)
    assert tracker.hold_intervals() == [(5.0, 8.0)]


def test_live_records_on_the_planners_clock_need_no_shift():
    tracker = PlanTracker()
    tracker.update(_state('done', 5.0, plan_start=0.0, plan_end=5.0, hold_start=1.0,
                          hold_end=2.0, target_depth=0.0), 5.0)
    assert tracker.span() == (0.0, 5.0)


def test_a_cast_resumed_after_a_latched_hold_is_followed_to_its_end():
    tracker = PlanTracker()
    first = {'plan_start': 0.0, 'plan_end': 10.0, 'hold_start': 5.0, 'hold_end': 8.0,
             'target_depth': 2.0}
    tracker.update(dict(_state('moving', 1.0, **first), source='cast.yaml'), 1.0)
    tracker.update({'state': 'paused', 'plan': 1, 'time': 3.0, 'source': 'cast.yaml',
                    'target_depth': 1.2}, 3.0)
    assert tracker.paused
    # Another cast from the same file is not this one; the rest of this one, re-timed, is.
    tracker.update(dict(_state('moving', 20.0, plan=2, **first), source='other.yaml'), 20.0)
    assert tracker.plan['plan'] == 1
    rest = {'plan_start': 30.0, 'plan_end': 38.0, 'hold_start': 33.0, 'hold_end': 36.0,
            'target_depth': 2.0}
    tracker.update(dict(_state('holding', 33.0, plan=3, **rest), source='cast.yaml (resumed)'),
                   33.0)
    assert not tracker.paused
    tracker.update(dict(_state('done', 38.0, plan=3, **rest), source='cast.yaml (resumed)'),
                   38.0)
    assert tracker.done_at == 38.0
    assert tracker.span() == (0.0, 38.0)  # from the cast's own start to the resumed end
    assert tracker.hold_intervals() == [(33.0, 36.0)]
