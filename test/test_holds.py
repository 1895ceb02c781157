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

"""Hold statistics, settle detection, the planner's hold monitor and the hold_event message."""

import json
import math

import numpy as np
import pytest

from tether_mpc.core.holds import FIELDS
from tether_mpc.core.holds import hears_depth
from tether_mpc.core.holds import hold_event
from tether_mpc.core.holds import hold_event_text
from tether_mpc.core.holds import HoldMonitor
from tether_mpc.core.holds import HoldStatistics
from tether_mpc.core.holds import MAX_TEXT_LENGTH
from tether_mpc.core.holds import parse_hold_event
from tether_mpc.core.holds import SettleDetector
from tether_mpc.core.settings import WinchLimits
from tether_mpc.core.trajectory import Trajectory

LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=0.5e-3)
PERIOD = 0.02
WALL = 1.7e9  # UTC minus steady time, s
PLAN = {'start_depth': 0.0, 'segments': [
    {'depth': 2.0, 'move_time': 4.0, 'hold_time': 20.0,
     'settle': {'tolerance': 0.05, 'time': 3.0}},
    {'depth': 1.0, 'move_time': 3.0, 'hold_time': 2.0},
    {'depth': 0.5, 'move_time': 2.0}]}


def test_statistics_match_numpy_and_are_none_without_readings():
    empty = HoldStatistics()
    assert empty.summary() == {'samples': 0, 'mean_depth': None, 'std_depth': None,
                               'min_depth': None, 'max_depth': None}
    depths = 1000.0 + np.random.default_rng(3).normal(0.0, 0.01, 500)  # deep: no cancellation
    statistics = HoldStatistics()
    for depth in depths:
        statistics.add(depth)
    assert statistics.count == 500
    assert statistics.mean == pytest.approx(depths.mean(), abs=1e-12)
    assert statistics.std == pytest.approx(depths.std(), rel=1e-9)
    assert (statistics.min, statistics.max) == (depths.min(), depths.max())
    one = HoldStatistics()
    one.add(2.5)
    assert one.summary() == {'samples': 1, 'mean_depth': 2.5, 'std_depth': 0.0,
                             'min_depth': 2.5, 'max_depth': 2.5}


def test_settling_needs_every_reading_within_tolerance_for_the_whole_time():
    detector = SettleDetector(2.0, 0.05, 3.0)
    times = np.arange(0.0, 12.0, 0.25)  # exact in binary
    depths = np.where(times < 4.0, 2.2, 2.04)  # outside until 4 s, then inside
    depths[24] = 2.06  # one reading outside at 6 s starts the window again
    settled = [t for t, d in zip(times, depths) if detector.add(t, d)]
    assert settled[0] == 9.25  # 6.25 s + 3 s
    assert detector.settled_at == 9.25
    assert detector.add(11.0, 5.0)  # settled stays settled
    # A silence longer than max_gap is no evidence: the window starts again after it.
    gappy = SettleDetector(2.0, 0.05, 3.0, max_gap=1.0)
    for t in (0.0, 0.5, 1.0, 2.5, 3.0, 4.0, 5.0):
        assert not gappy.add(t, 2.0)
    assert gappy.add(5.5, 2.0)  # 2.5 s .. 5.5 s
    assert not SettleDetector(2.0, 0.05, 1.0).add(0.0, math.nan)


def _run(trajectory, noise, seed=1, cut=True):
    """Follow a plan at the planner's period with depth readings; return records and plan."""
    monitor = HoldMonitor()
    rng = np.random.default_rng(seed)
    records = []
    t = 0.0
    while t <= trajectory.end_time + 1.0:
        records += monitor.follow(trajectory, 1, 'cast_plan', t)
        if hears_depth(trajectory, t):
            record = monitor.sample(t, trajectory.setpoint(t) + noise * rng.standard_normal())
            if record is not None:
                records.append(record)
                if cut:
                    trajectory = trajectory.end_hold(t + PERIOD)
        t = round(t + PERIOD, 9)
    return records, trajectory


def test_a_settle_hold_on_steady_depth_ends_early_and_is_reported_settled():
    records, trajectory = _run(Trajectory(PLAN, LIMITS), noise=0.005)
    kinds = [(r['event'], r['segment'], r['ended']) for r in records]
    assert kinds == [('settled', 1, None), ('hold', 1, 'settled'), ('hold', 2, 'time')]
    settled, first, second = records
    assert settled['settled'] == pytest.approx(7.0)  # 3 s after the hold began at 4 s
    assert first['start'] == 4.0 and first['end'] == pytest.approx(7.0 + PERIOD)
    assert first['samples'] == pytest.approx(151, abs=2)  # 50 Hz for 3 s
    assert first['mean_depth'] == pytest.approx(2.0, abs=0.003)
    assert first['std_depth'] == pytest.approx(0.005, rel=0.3)
    assert second['settled'] is None and not second['settle']
    # The rest of the plan re-timed from the cut: 17 s earlier, same shape.
    assert trajectory.duration == pytest.approx(Trajectory(PLAN, LIMITS).duration - 17.0 + PERIOD)
    assert second['start'] == pytest.approx(trajectory.segments[1].hold_start)
    for record in records:
        assert parse_hold_event(hold_event_text(record, 50.0, WALL))['event'] == record['event']


def test_a_settle_hold_on_noisy_depth_runs_to_its_maximum():
    records, trajectory = _run(Trajectory(PLAN, LIMITS), noise=0.05)
    assert [(r['event'], r['ended']) for r in records] == [('hold', 'time'), ('hold', 'time')]
    assert records[0]['settled'] is None and records[0]['settle']
    assert records[0]['end'] == 24.0  # its hold_time, whole
    assert trajectory.duration == Trajectory(PLAN, LIMITS).duration


def test_a_hold_passed_over_between_two_calls_and_an_interrupted_one_are_reported():
    trajectory = Trajectory(PLAN, LIMITS)
    monitor = HoldMonitor()
    assert monitor.follow(trajectory, 1, 'x', 1.0) == []
    # Nothing heard until well into segment 2's hold; then a new plan cuts it.
    ended = monitor.follow(trajectory, 1, 'x', 28.0)
    assert [(r['segment'], r['samples'], r['end']) for r in ended] == [(1, 0, 24.0)]
    for t in np.arange(28.0, 28.5, 0.1):
        monitor.sample(t, 1.0)
    cut = monitor.finish(trajectory, 1, 'x', 28.6)
    assert [(r['segment'], r['ended'], r['samples'], r['end']) for r in cut] == [
        (2, 'interrupted', 5, 28.6)]
    assert monitor.finish(trajectory, 1, 'x', 29.0) == []  # nothing under way any more
    # A new plan number starts afresh.
    assert monitor.follow(trajectory, 2, 'y', 0.0) == []
    assert monitor.sample(0.5, 1.0) is None  # not in a hold


def test_the_depth_is_heard_in_holds_and_just_before_them_only():
    trajectory = Trajectory(PLAN, LIMITS)
    heard = {t: hears_depth(trajectory, t) for t in (0.0, 2.9, 3.1, 10.0, 23.9, 24.5, 26.1,
                                                     28.0, 29.5, 40.0)}
    assert heard == {0.0: False, 2.9: False, 3.1: True, 10.0: True, 23.9: True, 24.5: False,
                     26.1: True, 28.0: True, 29.5: False, 40.0: False}


def test_a_hold_event_is_in_utc_and_round_trips():
    records, _ = _run(Trajectory(PLAN, LIMITS), noise=0.0)
    event = hold_event(records[1], 60.0, WALL)
    assert tuple(event) == FIELDS
    assert event['start'] == WALL + 4.0 and event['settled'] == pytest.approx(WALL + 7.0)
    assert event['time'] == 60.0
    text = hold_event_text(records[1], 60.0, WALL)
    assert len(text) < 1000
    assert parse_hold_event(text) == event
    unknown = json.loads(text)
    unknown['extra'] = 1
    assert 'extra' not in parse_hold_event(json.dumps(unknown))


def _event(**changes):
    records, _ = _run(Trajectory(PLAN, LIMITS), noise=0.005)
    event = json.loads(hold_event_text(records[1], 60.0, WALL))
    for key, value in changes.items():
        if value is KeyError:
            del event[key]
        else:
            event[key] = value
    return json.dumps(event)


@pytest.mark.parametrize('changes, reason', [
    ({'event': 'began'}, 'unknown hold event'),
    ({'plan': 0}, 'plan must be a whole number >= 1'),
    ({'segment': True}, 'segment must be a whole number'),
    ({'source': 5}, 'source must be text'),
    ({'source': 'x' * 201}, 'source must be text'),
    ({'target_depth': 'deep'}, 'target_depth must be a number'),
    ({'start': KeyError}, 'start must be a number'),
    ({'end': None}, 'end must be a number'),
    ({'end': WALL}, 'ends before it starts'),
    ({'settled': WALL + 100.0}, 'settled must lie within the hold'),
    ({'settled': None}, 'ended settled needs its settled time'),
    ({'settle': 'yes'}, 'settle must be true or false'),
    ({'settle': False}, 'did not ask to settle'),
    ({'ended': 'late'}, 'ended must be one of'),
    ({'samples': -1}, 'samples must be a whole number >= 0'),
    ({'samples': 0}, 'exactly when there are samples'),
    ({'mean_depth': None}, 'exactly when there are samples'),
    ({'std_depth': -0.1}, 'std_depth must not be negative'),
    ({'mean_depth': 5.0}, 'min_depth <= mean_depth <= max_depth'),
    ({'time': 'now'}, 'time must be a number'),
    ({'event': 'settled'}, 'a settled event has not ended'),
])
def test_a_malformed_hold_event_is_refused_with_its_reason(changes, reason):
    with pytest.raises(ValueError, match=reason):
        parse_hold_event(_event(**changes))


@pytest.mark.parametrize('text, reason', [
    ('x' * (MAX_TEXT_LENGTH + 1), 'too long'),
    ('[' * 3000, 'not JSON'),
    ('{"event": "hold"', 'not JSON'),
    ('[1, 2]', 'must be a JSON object'),
    ('{"event": "hold", "plan": NaN}', 'plan must be a whole number'),
    ('{"event": "hold", "plan": 1, "segment": 1, "source": "", "target_depth": Infinity}',
     'target_depth must be finite'),
])
def test_hostile_hold_event_text_is_refused(text, reason):
    with pytest.raises(ValueError, match=reason):
        parse_hold_event(text)
    with pytest.raises(ValueError, match='must be text'):
        parse_hold_event(b'{}')


def test_a_hold_is_redated_by_the_trusted_time():
    from tether_mpc.core.holds import redated
    event = {'event': 'hold', 'start': 946684800.0, 'end': 946684830.0, 'settled': None,
             'plan': 3}
    moved = redated(event, 1797228000.0 - 946684800.0)  # dated 2000 by a wrong wall clock
    assert (moved['start'], moved['end'], moved['settled']) == (1797228000.0, 1797228030.0,
                                                                None)
    assert moved['plan'] == 3 and event['start'] == 946684800.0  # the event itself kept
