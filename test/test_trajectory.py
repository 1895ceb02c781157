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


"""Cubic trajectory and cast-plan validation, against hand-derived values (no ROS)."""

import math

import numpy as np
import pytest

from tether_mpc.core.settings import DepthEnvelope
from tether_mpc.core.settings import WinchLimits
from tether_mpc.core.trajectory import CastPlanError
from tether_mpc.core.trajectory import cubic_coefficients
from tether_mpc.core.trajectory import DONE
from tether_mpc.core.trajectory import HOLDING
from tether_mpc.core.trajectory import MAX_SETTLE_TOLERANCE
from tether_mpc.core.trajectory import minimum_move_time
from tether_mpc.core.trajectory import move_plan
from tether_mpc.core.trajectory import MOVING
from tether_mpc.core.trajectory import plan_from
from tether_mpc.core.trajectory import resample_preview
from tether_mpc.core.trajectory import Trajectory
from tether_mpc.core.trajectory import TrajectorySettings

LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=0.5e-3)


def test_cubic_coefficients_of_the_paper_figure_8():
    # 0 -> 10 m over 20 s: a2 = 3 * 10 / 400 = 0.075, a3 = -2 * 10 / 8000 = -0.0025.
    assert cubic_coefficients(0.0, 10.0, 20.0) == pytest.approx((0.0, 0.0, 0.075, -0.0025))


def test_setpoint_matches_the_cubic_and_its_peak_speed():
    trajectory = Trajectory({'start_depth': 0.0,
                             'segments': [{'depth': 10.0, 'move_time': 20.0}]}, LIMITS)
    t = np.linspace(0.0, 20.0, 201)
    a0, a1, a2, a3 = cubic_coefficients(0.0, 10.0, 20.0)
    assert trajectory.setpoint(t) == pytest.approx(a0 + a1 * t + a2 * t ** 2 + a3 * t ** 3)
    speed = np.gradient(trajectory.setpoint(t), t)
    assert speed.max() == pytest.approx(1.5 * 10.0 / 20.0, rel=1e-3)  # at t = tf / 2
    assert speed[0] == pytest.approx(0.0, abs=1e-2) and speed[-1] == pytest.approx(0.0, abs=1e-2)
    assert trajectory.setpoint(-1.0) == 0.0 and trajectory.setpoint(99.0) == 10.0


def test_segments_join_at_rest_with_holds_and_phases():
    plan = {'start_depth': 0.0, 'segments': [
        {'depth': 5.0, 'move_time': 10.0, 'hold_time': 4.0},
        {'depth': 3.0, 'move_time': 6.0, 'hold_time': 2.0}]}
    trajectory = Trajectory(plan, LIMITS)
    assert trajectory.duration == 22.0
    assert trajectory.setpoint([10.0, 12.0, 14.0]) == pytest.approx([5.0, 5.0, 5.0])
    assert trajectory.setpoint(17.0) == pytest.approx(4.0)  # half way down from 5 to 3
    assert trajectory.phase(5.0) == (MOVING, 1)
    assert trajectory.phase(11.0) == (HOLDING, 1)
    assert trajectory.phase(15.0) == (MOVING, 2)
    assert trajectory.phase(21.0) == (HOLDING, 2)
    assert trajectory.phase(22.0) == (DONE, 2)
    mask = trajectory.hold_mask([5.0, 11.0, 15.0, 21.0, 23.0])
    assert mask.tolist() == [False, True, False, True, False]


def test_preview_is_the_next_setpoints():
    trajectory = Trajectory({'segments': [{'depth': 2.0, 'move_time': 4.0}]}, LIMITS)
    assert trajectory.preview(1.0, 0.5, 3) == pytest.approx(trajectory.setpoint([1.5, 2.0, 2.5]))


def test_auto_move_time_respects_speed_and_acceleration_limits():
    settings = TrajectorySettings(speed_fraction=0.5)
    trajectory = Trajectory({'segments': [{'depth': 10.0}]}, LIMITS, settings,
                            envelope=DepthEnvelope(max_depth=20.0))
    v, a = 0.5 * 0.75, 0.5 * 3.0  # half of 1500 Hz and 6000 Hz/s at 0.5 mm per pulse
    tf = trajectory.segments[0].move_time
    assert tf == pytest.approx(max(1.5 * 10.0 / v, math.sqrt(6.0 * 10.0 / a)))
    assert 1.5 * 10.0 / tf <= v + 1e-12 and 6.0 * 10.0 / tf ** 2 <= a + 1e-12
    # A short move is bound by acceleration instead of speed.
    assert minimum_move_time(0.01, v, a) == pytest.approx(math.sqrt(6.0 * 0.01 / a))
    assert minimum_move_time(0.0, v, a) == 0.0


@pytest.mark.parametrize('plan, message', [
    ({'segments': [{'depth': -1.0}]}, 'segment 1: depth -1.0 m is above the surface'),
    ({'segments': [{'depth': 1.0}, {'depth': float('nan')}]}, 'segment 2: depth: must be finite'),
    ({'segments': [{'depth': 11.0}]}, 'segment 1: depth 11.0 m is past the maximum depth 10.0'),
    ({'segments': [{'depth': 1.0, 'move_time': 0.0}]}, 'segment 1: move_time must be positive'),
    ({'segments': [{'depth': 1.0, 'move_time': -2.0}]}, 'segment 1: move_time must be positive'),
    ({'segments': [{'depth': 1.0}, {'depth': 2.0, 'hold_time': -1.0}]},
     'segment 2: hold_time must not be negative'),
    ({'segments': [{'depth': 1.0, 'speed': 3.0}]}, 'segment 1: unknown key(s) speed'),
    ({'segments': [{'move_time': 3.0}]}, 'segment 1: depth is missing'),
    ({'segments': [{'depth': 'deep'}]}, 'segment 1: depth: expected a number'),
    ({'segments': [{'depth': 1.0, 'move_time': float('inf')}]},
     'segment 1: move_time: must be finite'),
    ({'segments': []}, 'segments must be a non-empty list'),
    ({'segments': [{'depth': 1.0}], 'name': 'x'}, 'unknown key(s) name'),
    ({'start_depth': -0.5, 'segments': [{'depth': 1.0}]}, 'start_depth -0.5 m is above'),
    ([1, 2], 'cast plan: must be a mapping'),
    ({'segments': [5.0]}, 'segment 1: must be a mapping'),
])
def test_bad_plans_are_refused_naming_the_segment(plan, message):
    with pytest.raises(CastPlanError) as error:
        Trajectory(plan, LIMITS)
    assert message in str(error.value)


def test_a_plan_from_elsewhere_is_led_in_from_where_the_setpoint_is():
    plan = {'start_depth': 2.0, 'segments': [{'depth': 4.0, 'hold_time': 5.0}]}
    assert plan_from(plan, 2.03, 0.0) is plan  # close enough, at rest: as written
    led = plan_from(plan, 0.5, 0.0)
    assert led['start_depth'] == 0.5 and led['segments'][0] == {'depth': 2.0}
    assert led['segments'][1:] == plan['segments']
    trajectory = Trajectory(led, LIMITS)
    assert trajectory.setpoint(0.0) == pytest.approx(0.5)  # no jump
    assert trajectory.final_depth == 4.0
    # Still moving up at 0.1 m/s: the lead-in turns from that speed, without a kink.
    moving = Trajectory(plan_from(plan, 2.0, -0.1), LIMITS)
    assert moving.depth_rate(0.0) == pytest.approx(-0.1)
    assert moving.setpoint(0.0) == pytest.approx(2.0)
    # A malformed plan is passed on untouched, for the Trajectory to name its fault.
    for bad in ([1, 2], {'segments': 'x'}, {'start_depth': 'top', 'segments': []}):
        assert plan_from(bad, 1.0, 0.0) is bad


@pytest.mark.parametrize('plan, message', [
    ({'segments': [{'depth': 1.0, 'move_time': 1e-300}]}, 'segment 1: move_time 1e-300 s is too '
     'short (at least 0.001 s'),
    ({'segments': [{'depth': 1.0, 'move_time': 1e308}]}, 'segment 1: move_time 1e+308 s is too '
     'long (at most 604800 s)'),
    ({'segments': [{'depth': 1.0, 'hold_time': 1e308}]}, 'segment 1: hold_time 1e+308 s is too '
     'long'),
    ({'segments': [{'depth': 1.0, 'hold_time': 10 ** 330}]}, 'segment 1: hold_time: 1000000'),
    ({'segments': [{'depth': 1.0, 'hold_time': 10 ** 330}]}, 'is too large a number'),
    ({'start_depth': -10 ** 330, 'segments': [{'depth': 1.0}]}, 'start_depth: -1000000'),
    ({'segments': [{'depth': 1.0, 'hold_time': 4e5}, {'depth': 2.0, 'hold_time': 4e5}]},
     'segment 2: the plan would last more than 604800 s'),
    ({'segments': [{'depth': 1.0}] * 1002}, 'cast plan: 1002 segments, more than the'),
    ({'segments': [{'depth': 1.0, 1: 2, 'x': 3}]}, 'segment 1: unknown key(s) 1, x'),
])
def test_numbers_too_small_or_too_large_to_run_are_refused(plan, message):
    with pytest.raises(CastPlanError) as error:
        Trajectory(plan, LIMITS)
    assert message in str(error.value)
    assert len(str(error.value)) < 200


def test_a_move_too_short_to_time_is_no_move():
    # --depth 1e-320 then --depth 0 divided by ~0.
    there = Trajectory(move_plan(0.0, 1e-320), LIMITS)
    back = Trajectory(move_plan(there.final_depth, 0.0), LIMITS)
    for trajectory in (there, back):
        assert trajectory.duration == 0.0
        times = np.linspace(-1.0, 1.0, 21)
        assert np.all(np.isfinite(trajectory.setpoint(times)))
        assert np.all(trajectory.depth_rate(times) == 0.0)


def test_a_refusal_quotes_only_a_short_prefix_of_the_value():
    huge = [[0.5] * 1000] * 1000  # its repr is 5 MB
    with pytest.raises(CastPlanError) as error:
        Trajectory({'segments': [{'depth': 1.0, 'hold_time': huge}]}, LIMITS)
    assert str(error.value).startswith('segment 1: hold_time: expected a number, got [[0.5')
    assert len(str(error.value)) < 200


HOSTILE = [0, -0.0, 5e-324, 1e-320, 1e-300, 1e-12, 2.5, 1e6, 1e308, -1e308, 10 ** 330,
           -10 ** 330, math.nan, math.inf, -math.inf, True, None, 'x', [], {}, [1.0], {'a': 1}]
HOSTILE_FLOATS = [0.0, -0.0, 5e-324, 1e-320, 0.03, 2.0, 9.99, 1e308, -1e308, math.nan,
                  math.inf, -math.inf]


def _runs_or_is_refused(plan):
    try:
        trajectory = Trajectory(plan, LIMITS)
    except CastPlanError:
        return
    times = np.linspace(trajectory.start_time - 1.0, trajectory.end_time + 1.0, 41)
    assert np.all(np.isfinite(trajectory.setpoint(times)))
    assert np.all(np.isfinite(trajectory.depth_rate(times)))
    assert np.all((trajectory.setpoint(times) >= -1e-9) & (trajectory.setpoint(times) <= 10.0))


@pytest.mark.parametrize('key', ['start_depth', 'start_speed', 'segments', 'depth', 'move_time',
                                 'hold_time', 'settle', 'tolerance', 'time'])
def test_the_planner_runs_or_refuses_any_value_of_any_field(key):
    for value in HOSTILE:
        plan = {'start_depth': 1.0, 'segments': [{'depth': 2.0, 'move_time': 3.0,
                                                  'hold_time': 1.0}]}
        if key in plan:
            plan[key] = value
        elif key in ('tolerance', 'time'):
            plan['segments'][0]['settle'] = dict({'tolerance': 0.05, 'time': 0.5}, **{key: value})
        else:
            plan['segments'][0][key] = value
        for depth in HOSTILE_FLOATS:
            for speed in (0.0, -0.3, 0.3, 1e-320, math.nan, math.inf):
                _runs_or_is_refused(plan_from(plan, depth, speed))
        _runs_or_is_refused(plan)


def test_single_moves_run_or_are_refused_from_any_depth_to_any_depth():
    for start in HOSTILE_FLOATS:
        for target in HOSTILE:
            for speed in (0.0, 0.5, -0.5, 1e-320, math.nan):
                _runs_or_is_refused(move_plan(start, target, start_speed=speed))
                _runs_or_is_refused(move_plan(start, target, 1e-300, 1e308, speed))


def test_preview_resampling_shifts_onto_the_controllers_grid():
    values = np.arange(10) * 0.1  # a ramp, 0.05 s apart
    got = resample_preview(values, 0.05, 0.02, 0.05, 4)
    assert got == pytest.approx([0.14, 0.24, 0.34, 0.44])
    assert resample_preview(values, 0.05, 0.0, 0.1, 8)[-1] == pytest.approx(0.9)  # held


def test_a_move_that_starts_in_motion_is_smooth_and_within_the_limits():
    limits = WinchLimits()
    settings = TrajectorySettings()
    going_down = Trajectory(move_plan(1.0, 3.0), limits, settings)
    t = 1.0
    depth, speed = going_down.setpoint(t), going_down.depth_rate(t)
    assert speed > 0.3
    turn = Trajectory(move_plan(depth, 0.5, start_speed=speed), limits, settings, start_time=t)
    times = t + np.linspace(0.0, turn.duration, 2001)
    values = turn.setpoint(times)
    assert turn.setpoint(t) == pytest.approx(depth) and turn.depth_rate(t) == pytest.approx(speed)
    assert values[-1] == 0.5 and turn.depth_rate(times[-1]) == 0.0
    speeds = np.gradient(values, times)
    accels = np.gradient(speeds, times)
    assert np.max(np.abs(speeds)) <= turn.max_speed * 1.01
    assert np.max(np.abs(accels[5:-5])) <= turn.max_accel * 1.02
    assert values.max() > depth  # it carries on down before turning


def test_turning_round_past_the_depth_range_is_refused():
    limits = WinchLimits()
    with pytest.raises(CastPlanError, match='turning round'):
        Trajectory(move_plan(9.9, 5.0, start_speed=0.5), limits, TrajectorySettings())
    with pytest.raises(CastPlanError, match='start_speed'):
        Trajectory(move_plan(1.0, 2.0, start_speed=5.0), limits, TrajectorySettings())


def test_the_remaining_plan_continues_from_the_current_segment():
    plan = {'start_depth': 0.0, 'segments': [
        {'depth': 2.0, 'move_time': 10.0, 'hold_time': 5.0},
        {'depth': 1.0, 'move_time': 6.0, 'hold_time': 4.0}, {'depth': 0.0, 'move_time': 8.0}]}
    trajectory = Trajectory(plan, LIMITS)
    # Mid-move: the move is re-timed from the limits (no move_time), its hold kept whole.
    assert trajectory.remaining_plan(4.0) == {'segments': [
        {'depth': 2.0, 'hold_time': 5.0},
        {'depth': 1.0, 'move_time': 6.0, 'hold_time': 4.0},
        {'depth': 0.0, 'move_time': 8.0, 'hold_time': 0.0}]}
    # In the first hold, 2 s of it gone: 3 s are left.
    rest = trajectory.remaining_plan(12.0)
    assert rest['segments'][0] == {'depth': 2.0, 'hold_time': pytest.approx(3.0)}
    assert len(rest['segments']) == 3
    # Done: hold the last depth, no time left.
    assert trajectory.remaining_plan(100.0) == {'segments': [{'depth': 0.0, 'hold_time': 0.0}]}
    # What is left runs as a plan of its own from where the payload is.
    resumed = Trajectory(dict(rest, start_depth=1.9), LIMITS)
    assert resumed.final_depth == 0.0


SETTLE_PLAN = {'start_depth': 0.0, 'segments': [
    {'depth': 2.0, 'move_time': 10.0, 'hold_time': 30.0,
     'settle': {'tolerance': 0.05, 'time': 5.0}},
    {'depth': 1.0, 'move_time': 6.0, 'hold_time': 4.0},
    {'depth': 0.0, 'move_time': 8.0, 'hold_time': 10.0, 'settle': {'tolerance': 0.1, 'time': 2}}]}


def _without_settle(plan):
    return dict(plan, segments=[{k: v for k, v in s.items() if k != 'settle'}
                                for s in plan['segments']])


def test_a_settle_plan_runs_as_its_maximum_until_a_hold_is_ended():
    settle = Trajectory(SETTLE_PLAN, LIMITS)
    plain = Trajectory(_without_settle(SETTLE_PLAN), LIMITS)
    times = np.linspace(-1.0, 70.0, 7101)
    assert np.array_equal(settle.setpoint(times), plain.setpoint(times))  # bit for bit
    assert np.array_equal(settle.hold_mask(times), plain.hold_mask(times))
    assert settle.segments[0].settle == (0.05, 5.0) and settle.segments[1].settle is None
    assert settle.segments[2].settle == (0.1, 2.0)


def test_ending_a_settled_hold_re_times_the_rest_of_the_plan():
    trajectory = Trajectory(SETTLE_PLAN, LIMITS)
    ended = trajectory.end_hold(16.0)  # 6 s into the 30 s hold: 24 s saved
    assert trajectory.duration == 68.0 and ended.duration == 44.0  # the original is kept
    first = ended.segments[0]
    assert first.hold_start == 10.0 and first.end_time == 16.0 and first.settled
    assert not ended.segments[1].settled
    assert ended.phase(15.9) == (HOLDING, 1) and ended.phase(16.0) == (MOVING, 2)
    later = np.linspace(16.0, 44.0, 2801)
    assert ended.setpoint(later) == pytest.approx(trajectory.setpoint(later + 24.0), abs=1e-12)
    assert np.array_equal(ended.setpoint(np.linspace(0.0, 16.0, 1601)),
                          trajectory.setpoint(np.linspace(0.0, 16.0, 1601)))
    assert ended.hold_mask([12.0, 16.5, 23.0])[[0, 2]].all()
    with pytest.raises(ValueError, match='no hold is under way'):
        trajectory.end_hold(5.0)


def test_the_remaining_plan_carries_the_settle_rule_on():
    trajectory = Trajectory(SETTLE_PLAN, LIMITS)
    moving = trajectory.remaining_plan(4.0)['segments']
    assert moving[0] == {'depth': 2.0, 'hold_time': 30.0,
                         'settle': {'tolerance': 0.05, 'time': 5.0}}
    assert 'settle' not in moving[1]
    assert moving[2]['settle'] == {'tolerance': 0.1, 'time': 2.0}
    holding = trajectory.remaining_plan(20.0)['segments'][0]
    assert holding['hold_time'] == pytest.approx(20.0) and holding['settle']['time'] == 5.0
    # Less of the hold left than its settle time: it runs out, as it would have.
    assert 'settle' not in trajectory.remaining_plan(37.0)['segments'][0]
    assert Trajectory(dict(trajectory.remaining_plan(20.0), start_depth=2.0),
                      LIMITS).segments[0].settle == (0.05, 5.0)


@pytest.mark.parametrize('segment, message', [
    ({'depth': 1.0, 'settle': {'tolerance': 0.1, 'time': 1.0}}, 'segment 1: settle needs a '
     'hold_time above 0 s'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': 0.1}, 'segment 1: settle: must be a mapping '
     'with tolerance, time'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': None}, 'segment 1: settle: must be a mapping'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'time': 1.0}}, 'segment 1: settle: tolerance '
     'is missing'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'tolerance': 0.1}}, 'settle: time is missing'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'tolerance': 0.1, 'time': 1.0, 'x': 1}},
     'segment 1: settle: unknown key(s) x'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'tolerance': 0.0, 'time': 1.0}},
     'tolerance 0 m must be above 0'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'tolerance': MAX_SETTLE_TOLERANCE + 1,
                                                 'time': 1.0}}, 'and at most 10 m'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'tolerance': 'x', 'time': 1.0}},
     'segment 1: settle: tolerance: expected a number'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'tolerance': 0.1, 'time': math.nan}},
     'settle: time: must be finite'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'tolerance': 0.1, 'time': 0.0}},
     'settle: time must be positive'),
    ({'depth': 1.0, 'hold_time': 5.0, 'settle': {'tolerance': 0.1, 'time': 6.0}},
     'time 6 s is longer than hold_time 5 s, so it could never settle'),
])
def test_a_bad_settle_rule_is_refused_naming_the_segment(segment, message):
    with pytest.raises(CastPlanError) as error:
        Trajectory({'segments': [segment]}, LIMITS)
    assert message in str(error.value)
