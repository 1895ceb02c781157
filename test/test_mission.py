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

"""Missions: the format (refused with the line named), the schedule, failures, restarts."""

import hashlib
import json
from pathlib import Path

import pytest
from tether_mpc.core.mission import Inputs
from tether_mpc.core.mission import MissionError
from tether_mpc.core.mission import MissionRunner
from tether_mpc.core.mission import parse_mission
from tether_mpc.core.mission import utc_seconds
from tether_mpc.core.mission import utc_text
from tether_mpc.io.missions import load_mission
from tether_mpc.io.missions import mission_text
from tether_mpc.io.missions import parse_mission_text

ROOT = Path(__file__).resolve().parents[1]
T0 = utc_seconds('2026-12-14T06:00:00Z', ())
PLAN = {'start_depth': 0.0, 'segments': [{'depth': 1.0, 'move_time': 5.0, 'hold_time': 2.0},
                                         {'depth': 0.0, 'move_time': 5.0}]}


def mission(**changes):
    data = {'name': 'test', 'start': '2026-12-14T06:00:00Z', 'interval': 600, 'count': 3,
            'casts': [{'plan': PLAN}], 'time_limit': 60}
    data.update(changes)
    return parse_mission({k: v for k, v in data.items() if v is not None})


def digest(text):
    return hashlib.sha256(text.encode()).hexdigest()[:12]


class FakeStack:
    """The planner and stepper as the runner sees them: plans take ``duration`` s to run."""

    def __init__(self, duration=20.0):
        self.duration = duration
        self.plan = 0
        self.steady = 1000.0
        self.cast_state = {'state': 'waiting', 'plan': 0, 'segment': 0, 'segments': 0,
                           'source': '', 'time': self.steady}
        self.states = [self.cast_state]
        self.safety = {'state': 'ok', 'latched': False}
        self.answers = []
        self.sent = []  # (utc, action)
        self.refuse = None
        self.ends = None
        self.answer = True

    def set_state(self, state, plan=None, source='cast_plan'):
        self.cast_state = {'state': state, 'plan': self.plan if plan is None else plan,
                           'segment': 1, 'segments': 2, 'source': source, 'time': self.steady,
                           'target_depth': 1.0, 'plan_start': 0.0, 'hold_start': 0.0,
                           'hold_end': 0.0, 'plan_end': 0.0}
        self.states.append(self.cast_state)

    def take(self, now, actions):
        for action in actions:
            if 'send' not in action:
                continue
            self.sent.append((now, action))
            if action['send'] == 'cast_plan' and self.answer:
                fields = {'node': 'trajectory_publisher', 'command': 'cast_plan',
                          'plan_hash': digest(action['text'])}
                if self.refuse:
                    self.answers.append(dict(fields, accepted=False, reason=self.refuse))
                    continue
                self.plan += 1
                self.answers.append(dict(fields, accepted=True, plan=self.plan))
                self.set_state('moving')
                self.ends = self.steady + self.duration
            elif action['send'] == 'tare':
                self.answers.append({'node': 'depth_sensor', 'command': 'tare',
                                     'accepted': False})

    def inputs(self):
        if self.ends is not None and self.steady >= self.ends:
            self.ends = None
            self.set_state('done')
        inputs = Inputs(steady=self.steady, cast_state=self.cast_state,
                        cast_states=self.states, safety=self.safety, answers=self.answers)
        self.states, self.answers = [], []
        return inputs

    def casts(self):
        return [(now, action) for now, action in self.sent if action['send'] == 'cast_plan']


def run(runner, stack, start, end, step=0.5):
    now = start
    while now <= end:
        stack.take(now, runner.step(now, stack.inputs()))
        now += step
        stack.steady += step
    return now


def results(runner):
    return [(entry['slot'], entry['result']) for entry in runner.state['recent']]


# The format.

def test_the_example_mission_loads_with_its_file_cast_inlined():
    loaded = load_mission(ROOT / 'config' / 'missions' / 'hourly.yaml')
    assert loaded.slots is None and loaded.on_failure == 'retry_once'  # hourly, until stopped
    assert loaded.casts[0]['segments'][0]['depth'] == 5.0  # from config/casts/shallow.yaml
    assert loaded.quiet == ((22 * 60, 4 * 60),)
    # The text sent on the mission topic is the same mission (the node sees inline plans).
    assert parse_mission_text(mission_text(loaded)).digest == loaded.digest


@pytest.mark.parametrize('change, bad, words', [
    ('- {depth: 4.0, hold_time: 30.0}', '        - {depth: 40.0, hold_time: 30.0}',
     'casts[1].plan: segment 1: depth 40'),
    ('interval:', 'interval: 0', 'interval: 0 s is outside'),
    ('on_failure:', 'on_failure: again', "on_failure: 'again' is not one of"),
    ('- {from:', '  - {from: "25:00", to: "04:00"}', 'quiet[0].from: expected a UTC time'),
    ('start:', 'start: "2026-12-14T06:00:00"', 'start: '),
    ('# count:', 'count: 2.5', 'count: expected a whole number'),
    ('- file:', '  - file: ../casts/nowhere.yaml', 'casts[0].file: cannot read cast plan'),
])
def test_a_bad_mission_file_is_refused_with_its_line_named(tmp_path, change, bad, words):
    lines = (ROOT / 'config' / 'missions' / 'hourly.yaml').read_text().splitlines()
    index = next(i for i, line in enumerate(lines) if line.strip().startswith(change))
    lines[index] = bad
    (tmp_path / 'missions').mkdir()
    (tmp_path / 'casts').mkdir()
    (tmp_path / 'casts' / 'shallow.yaml').write_text(
        (ROOT / 'config' / 'casts' / 'shallow.yaml').read_text())
    path = tmp_path / 'missions' / 'bad.yaml'
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(MissionError) as error:
        load_mission(path)
    assert f'bad.yaml line {index + 1}: {words}' in str(error.value), str(error.value)


def test_mission_checks_refuse_what_cannot_run():
    with pytest.raises(MissionError, match='give either times or start'):
        mission(times=['2026-12-14T06:00:00Z'])
    with pytest.raises(MissionError, match=r'times\[1\]: times must be in order'):
        mission(start=None, interval=None, count=None,
                times=['2026-12-14T06:00:00Z', '2026-12-14T05:00:00Z'])
    with pytest.raises(MissionError, match='must be UTC'):
        mission(start='2026-12-14T06:00:00+01:00')
    with pytest.raises(MissionError, match='give count or until'):
        mission(until='2026-12-15T06:00:00Z')
    with pytest.raises(MissionError, match=r'casts\[0\].file: a cast file must be inlined'):
        mission(casts=[{'file': 'x.yaml'}])
    with pytest.raises(MissionError, match=r'casts\[0\]: plan is missing'):
        mission(casts=[{}])
    with pytest.raises(MissionError, match='unknown key'):
        mission(colour='red')
    with pytest.raises(MissionError, match='write the time in quotes'):
        mission(quiet=[{'from': 1320, 'to': '04:00'}])
    with pytest.raises(MissionError, match='quiet period needs a length'):
        mission(quiet=[{'from': '04:00', 'to': '04:00'}])
    with pytest.raises(MissionError, match=r'casts\[0\].plan: segment 2: move_time'):
        mission(casts=[{'plan': {'segments': [{'depth': 1.0}, {'depth': 0.0,
                                                               'move_time': -1}]}}])
    with pytest.raises(MissionError, match='not valid YAML'):
        parse_mission_text('a: [')


def test_a_mission_topic_text_may_not_name_files_and_unquoted_yaml_times_are_taken():
    text = 'start: 2026-12-14T06:00:00Z\ninterval: 60\ncasts:\n  - file: x.yaml\n'
    with pytest.raises(MissionError, match='line 4: casts'):
        parse_mission_text(text)
    taken = parse_mission_text(text.replace('  - file: x.yaml', '  - plan: {segments: '
                                            '[{depth: 1.0}]}'))
    assert taken.start == T0 and taken.slot_time(2) == T0 + 120.0


def test_the_default_time_limit_covers_the_plan_a_lead_in_and_a_margin():
    taken = mission(time_limit=None)
    # 12 s of plan, a lead-in from 10 m at 0.8 of 0.75 m/s and 1 m/s^2 (25 s), 30 s margin.
    assert 12.0 + 25.0 + 30.0 - 0.1 < taken.time_limits[0] < 12.0 + 25.0 + 30.0 + 0.1
    own = mission(casts=[{'plan': PLAN, 'time_limit': 9.0}])
    assert own.time_limits == (9.0,)


# The schedule.

def test_slots_from_start_interval_count_until_and_times():
    assert mission().slots == 3 and mission().slot_time(2) == T0 + 1200.0
    assert mission().slot_time(3) is None
    until = mission(count=None, until='2026-12-14T07:00:00Z')
    assert until.slots == 7 and until.slot_time(6) == T0 + 3600.0
    assert mission(count=None).slots is None and mission(count=None).slot_time(10 ** 6)
    times = mission(start=None, interval=None, count=None,
                    times=['2026-12-14T06:00:00Z', '2026-12-14T06:00:30.5Z'])
    assert times.slots == 2 and times.slot_time(1) == T0 + 30.5
    assert utc_text(times.slot_time(1)) == '2026-12-14T06:00:30.500Z'


def test_each_slot_runs_once_at_its_time_and_the_mission_ends():
    runner, stack = MissionRunner(mission(), T0 - 100.0), FakeStack()
    run(runner, stack, T0 - 100.0, T0 + 1300.0)
    starts = [now for now, _ in stack.casts()]
    assert starts == [T0, T0 + 600.0, T0 + 1200.0]
    assert results(runner) == [(0, 'done'), (1, 'done'), (2, 'done')]
    assert runner.state['state'] == 'done' and runner.describe(T0)['next_slot'] is None


def test_quiet_periods_across_midnight_skip_their_slots():
    night = mission(start='2026-12-14T21:00:00Z', interval=3600, count=9,
                    quiet=[{'from': '22:30', 'to': '02:00'}])
    runner, stack = MissionRunner(night, night.start - 1.0), FakeStack(duration=10.0)
    run(runner, stack, night.start - 1.0, night.start + 8 * 3600.0 + 60.0, step=5.0)
    assert results(runner) == [(0, 'done'), (1, 'done'), (2, 'skipped'), (3, 'skipped'),
                               (4, 'skipped'), (5, 'done'), (6, 'done'), (7, 'done'),
                               (8, 'done')]
    assert 'quiet period 22:30-02:00' in runner.state['recent'][2]['reason']


def test_a_winch_not_ready_waits_within_start_window_then_skips_with_the_reason():
    runner, stack = MissionRunner(mission(start_window=30), T0 - 1.0), FakeStack()
    stack.safety = {'state': 'operator stop', 'latched': True}
    run(runner, stack, T0 - 1.0, T0 + 10.0)
    assert not stack.casts() and runner.state['next'] == 0
    stack.safety = {'state': 'ok', 'latched': False}
    run(runner, stack, T0 + 10.5, T0 + 20.0)
    assert [now for now, _ in stack.casts()] == [T0 + 10.5]  # late, but within the window
    # Someone else's plan replaces slot 0's and runs past slot 1's window: slot 1 is skipped.
    stack.ends = None
    stack.set_state('moving', plan=99, source='depth_command 3 m')
    run(runner, stack, T0 + 20.5, T0 + 640.0)
    assert results(runner) == [(0, 'failed'), (1, 'skipped')]
    assert 'replaced by plan 99 (depth_command 3 m)' in runner.state['recent'][0]['reason']
    assert 'not ready within start_window (30 s): a cast is under way' in \
        runner.state['recent'][1]['reason']


def test_slots_missed_in_a_long_outage_are_counted_and_never_run_late():
    taken = mission(count=100)
    runner, stack = MissionRunner(taken, T0 - 1.0), FakeStack()
    run(runner, stack, T0 - 1.0, T0 + 30.0)
    kept = runner.progress()
    # Four hours later (the buoy had no power): 24 slots passed.
    later = MissionRunner(taken, T0, kept)
    stack.steady += 4 * 3600.0
    run(later, stack, T0 + 4 * 3600.0 + 10.0, T0 + 4 * 3600.0 + 20.0)
    assert later.state['counts']['missed'] == 23  # slots 1 .. 23; slot 24 is due now
    assert 'slots 1 .. 23' in later.state['recent'][1]['reason']
    assert [now for now, _ in stack.casts()] == [T0, T0 + 4 * 3600.0 + 10.0]
    assert stack.casts()[-1][1]['slot'] == 24


def test_a_new_mission_does_not_count_slots_before_it_was_taken():
    runner, stack = MissionRunner(mission(count=10), T0 + 3000.0), FakeStack()
    run(runner, stack, T0 + 3000.0, T0 + 3010.0)
    assert runner.state['counts']['missed'] == 0 and runner.state['next'] == 5


# Failures.

def test_retry_once_retries_a_refused_cast_once():
    runner, stack = MissionRunner(mission(on_failure='retry_once'), T0 - 1.0), FakeStack()
    stack.refuse = 'no depth reading yet'
    run(runner, stack, T0 - 1.0, T0 + 5.0)
    assert len(stack.casts()) == 2 and [a['attempt'] for _, a in stack.casts()] == [1, 2]
    assert results(runner) == [(0, 'failed')]
    assert 'refused by the planner: no depth reading yet' in runner.state['recent'][0]['reason']
    stack.refuse = None
    run(runner, stack, T0 + 5.5, T0 + 650.0)
    assert results(runner)[1] == (1, 'done') and runner.state['recent'][1]['attempts'] == 1


def test_retry_once_succeeds_on_the_second_attempt_after_a_time_limit():
    runner, stack = MissionRunner(mission(on_failure='retry_once', time_limit=10),
                                  T0 - 1.0), FakeStack(duration=15.0)
    run(runner, stack, T0 - 1.0, T0 + 12.0)
    assert runner.state['retry'] is not None and len(stack.casts()) == 1
    stack.duration = 5.0
    run(runner, stack, T0 + 12.5, T0 + 30.0)  # the first plan ends, then the retry runs
    assert results(runner) == [(0, 'done')] and runner.state['retried'] == 1
    assert runner.state['recent'][0]['attempts'] == 2


def test_skip_records_the_failure_and_goes_on():
    runner, stack = MissionRunner(mission(on_failure='skip'), T0 - 1.0), FakeStack()
    stack.answer = False  # the planner never answers
    run(runner, stack, T0 - 1.0, T0 + 15.0)
    assert results(runner) == [(0, 'failed')] and len(stack.casts()) == 1
    assert 'no answer from the planner' in runner.state['recent'][0]['reason']
    assert runner.state['state'] == 'waiting'


def test_surface_and_stop_sends_the_payload_up_and_ends_the_mission():
    runner, stack = MissionRunner(mission(on_failure='surface_and_stop', time_limit=10),
                                  T0 - 1.0), FakeStack(duration=100.0)
    run(runner, stack, T0 - 1.0, T0 + 1300.0)
    sent = [action for _, action in stack.sent]
    assert [a['send'] for a in sent] == ['cast_plan', 'depth_command']
    assert sent[1]['value'] == 0.0
    assert runner.state['state'] == 'stopped' and 'surface_and_stop' in runner.state['reason']
    assert 'time limit 10 s passed' in runner.state['recent'][0]['reason']


def test_a_plan_resumed_after_a_safety_hold_is_the_same_cast():
    runner, stack = MissionRunner(mission(), T0 - 1.0), FakeStack(duration=10.0)
    run(runner, stack, T0 - 1.0, T0 + 2.0)
    stack.ends = None
    stack.set_state('paused')
    stack.safety = {'state': 'operator stop', 'latched': True}
    run(runner, stack, T0 + 2.5, T0 + 20.0)
    stack.safety = {'state': 'ok', 'latched': False}
    stack.plan += 1
    stack.set_state('moving', source='cast_plan (resumed)')
    stack.ends = stack.steady + 5.0
    run(runner, stack, T0 + 20.5, T0 + 30.0)
    assert results(runner) == [(0, 'done')] and len(stack.casts()) == 1
    assert runner.state['recent'][0]['result'] == 'done'


def test_a_cast_held_by_a_latch_past_its_time_limit_fails_saying_so():
    runner, stack = MissionRunner(mission(time_limit=20), T0 - 1.0), FakeStack()
    run(runner, stack, T0 - 1.0, T0 + 2.0)
    stack.ends = None
    stack.set_state('paused')
    stack.safety = {'state': 'stall', 'latched': True}
    run(runner, stack, T0 + 2.5, T0 + 30.0)
    assert results(runner) == [(0, 'failed')]
    assert 'stopped by a safety latch: stall' in runner.state['recent'][0]['reason']


def test_tare_before_cast_sends_the_tare_then_the_plan():
    runner, stack = MissionRunner(mission(tare_before_cast=True), T0 - 1.0), FakeStack()
    run(runner, stack, T0 - 1.0, T0 + 30.0)
    assert [a['send'] for _, a in stack.sent] == ['tare', 'cast_plan']
    assert results(runner) == [(0, 'done')]


# Stop and restart.

def test_stop_ends_the_mission_after_the_current_cast():
    runner, stack = MissionRunner(mission(), T0 - 1.0), FakeStack()
    run(runner, stack, T0 - 1.0, T0 + 5.0)
    assert 'after the current cast' in runner.stop()
    assert runner.state['state'] == 'stopping'
    run(runner, stack, T0 + 5.5, T0 + 1300.0)
    assert results(runner) == [(0, 'done')] and len(stack.casts()) == 1
    assert runner.state['state'] == 'stopped'
    idle = MissionRunner(mission(), T0 - 1.0)
    assert idle.stop().startswith('stopped') and idle.finished


def test_the_cast_running_at_a_restart_is_interrupted_never_rerun_and_the_next_is_on_time():
    taken = mission()
    runner, stack = MissionRunner(taken, T0 - 1.0), FakeStack()
    run(runner, stack, T0 - 1.0, T0 + 615.0)  # slot 1 runs now
    assert runner.state['running']['slot'] == 1
    kept = json.loads(json.dumps(runner.progress()))  # through a file
    # Every process killed; the stack comes back with a recovery plan of its own.
    restarted = MissionRunner(parse_mission(taken.data), T0 + 620.0, kept)
    stack.ends = None
    stack.plan = 1
    stack.set_state('moving', source='restart recovery: come up slowly')
    run(restarted, stack, T0 + 620.0, T0 + 700.0)
    assert results(restarted)[-1] == (1, 'interrupted') and not restarted.state['running']
    stack.set_state('done', source='restart recovery: come up slowly')
    run(restarted, stack, T0 + 700.5, T0 + 1300.0)
    slots = [action['slot'] for _, action in stack.casts()]
    assert slots == [0, 1, 2]  # slot 1 was not sent again
    assert stack.casts()[-1][0] == T0 + 1200.0
    assert results(restarted) == [(0, 'done'), (1, 'interrupted'), (2, 'done')]


def test_progress_round_trips_and_another_missions_progress_is_refused():
    runner = MissionRunner(mission(), T0 - 1.0)
    run(runner, FakeStack(), T0 - 1.0, T0 + 30.0)
    again = MissionRunner(mission(), T0, runner.progress())
    assert again.progress() == runner.progress()
    with pytest.raises(MissionError, match='another mission'):
        MissionRunner(mission(count=4), T0, runner.progress())
    broken = dict(runner.progress(), counts='many')
    with pytest.raises(MissionError, match='not sound'):
        MissionRunner(mission(), T0, broken)


def test_a_mission_with_every_slot_past_says_nothing_would_run():
    past = MissionRunner(mission(count=3), T0 + 3 * 600.0 + 3600.0)
    assert 'every slot of mission' in past.nothing_to_run()
    assert 'nothing would run' in past.nothing_to_run()
    assert MissionRunner(mission(count=3), T0).nothing_to_run() is None
    assert MissionRunner(mission(count=None), T0 + 1e6).nothing_to_run() is None  # no end


# A clock that lies: the wall time stepped with is the real time plus an error that changes.

YEAR = 365 * 86400.0


def run_lying(runner, stack, start, end, error, step=5.0):
    """Step from real ``start`` to ``end`` with the wall clock ``error(real)`` s off."""
    real = start
    while real <= end:
        now = real + error(real)
        before = len(stack.casts())
        stack.take(now, runner.step(now, stack.inputs()))
        stack.reals = getattr(stack, 'reals', []) + [real] * (len(stack.casts()) - before)
        real += step
        stack.steady += step
    return real


def cast_slots(stack):
    return [action['slot'] for _, action in stack.casts()]


def test_booted_a_year_ahead_then_corrected_the_mission_casts_on_its_slots():
    taken = mission(count=10)
    runner, stack = MissionRunner(taken, T0 - 100.0 + YEAR), FakeStack()
    # A year ahead: every slot looks past, the mission ends done with nothing cast ...
    run_lying(runner, stack, T0 - 100.0, T0 - 50.0, lambda real: YEAR)
    assert runner.state['state'] == 'done' and not stack.casts()
    # ... until the clock is corrected: the slots are due again, each cast at its time.
    run_lying(runner, stack, T0 - 45.0, T0 + 10 * 600.0, lambda real: 0.0)
    assert cast_slots(stack) == list(range(10))
    assert [now for now, _ in stack.casts()] == [T0 + k * 600.0 for k in range(10)]
    assert runner.state['state'] == 'done' and runner.state['counts']['done'] == 10
    assert runner.state['counts']['missed'] == 0
    assert runner.state['clock'][-1]['event'] == 'clock_back'


def test_a_restart_on_the_right_clock_takes_back_what_a_year_ahead_clock_missed():
    taken = mission(count=None)
    runner, stack = MissionRunner(taken, T0 - 100.0), FakeStack()
    run_lying(runner, stack, T0 - 100.0, T0 + 30.0, lambda real: 0.0)  # slot 0 done
    run_lying(runner, stack, T0 + 35.0, T0 + 60.0, lambda real: YEAR)  # a year of slots missed
    assert runner.state['counts']['missed'] > 50000
    kept = json.loads(json.dumps(runner.progress()))
    restarted = MissionRunner(parse_mission(taken.data), T0 + 100.0, kept)
    run_lying(restarted, stack, T0 + 100.0, T0 + 1300.0, lambda real: 0.0)
    # The cast the wrong clock sent as a slot a year on is kept at the slot it really ran at
    # (by steady time): that slot a year on will run when it comes.
    ahead = cast_slots(stack)[1]
    assert ahead > 50000 and cast_slots(stack) == [0, ahead, 1, 2]
    assert restarted.state['ran'] == [[0, 2]]
    assert [run['slot'] for run in restarted.state['runs']] == [0, 0, 1, 2]
    assert restarted.state['counts'] == {'done': 4, 'failed': 0, 'missed': 0, 'skipped': 0,
                                         'interrupted': 0}
    assert restarted.state['clock'][-1]['event'] == 'clock_back'


def test_booted_at_2000_then_stepped_to_now_runs_no_slot_twice():
    taken = mission(count=6)
    runner, stack = MissionRunner(taken, T0 - 100.0), FakeStack()
    run_lying(runner, stack, T0 - 100.0, T0 + 1230.0, lambda real: 0.0)  # slots 0 .. 2 done
    kept = json.loads(json.dumps(runner.progress()))
    y2000 = utc_seconds('2000-01-01T00:00:00Z', ())
    # The computer boots with 2000 (no real-time clock), then NTP steps it to now.
    restarted = MissionRunner(parse_mission(taken.data), y2000, kept)
    run_lying(restarted, stack, T0 + 1300.0, T0 + 1400.0, lambda real: y2000 - T0)
    assert restarted.state['state'] == 'waiting' and cast_slots(stack) == [0, 1, 2]
    run_lying(restarted, stack, T0 + 1405.0, T0 + 3400.0, lambda real: 0.0)
    assert cast_slots(stack) == [0, 1, 2, 3, 4, 5]
    assert [now for now, _ in stack.casts()][3:] == [T0 + k * 600.0 for k in (3, 4, 5)]
    assert restarted.state['state'] == 'done' and restarted.state['counts']['done'] == 6


def test_two_hours_ahead_then_one_back_casts_at_once_and_never_twice():
    taken = mission(count=None)
    runner, stack = MissionRunner(taken, T0 - 100.0), FakeStack()

    def error(real):
        if real < T0 + 1500.0:
            return 0.0
        if real < T0 + 3000.0:
            return 7200.0  # +2 h
        if real < T0 + 9000.0:
            return 3600.0  # then -1 h
        return 0.0  # then right
    run_lying(runner, stack, T0 - 100.0, T0 + 3 * 3600.0, error)
    # A cast every interval of real time throughout: none lost to the +2 h step, none to the
    # -1 h step (the schedule moves back to the slot then due), none to the correction.
    assert stack.reals == [T0 + k * 600.0 for k in range(19)]
    assert cast_slots(stack)[3:5] == [15, 16]  # as the +2 h clock named them
    # Each cast is kept at the slot it really ran at (by steady time), none twice, none missed.
    assert [run['slot'] for run in runner.state['runs']] == list(range(18))
    assert runner.state['running']['slot'] == 18  # the last one, still under way
    assert runner.state['ran'] == [[0, 17]] and runner.state['missed'] == []
    assert runner.state['counts']['done'] == 18 and runner.state['counts']['missed'] == 0
    assert sum(1 for e in runner.state['clock'] if e['event'] == 'clock_back') == 2


def test_a_clock_not_trusted_never_ends_the_mission():
    runner, stack = MissionRunner(mission(count=2), T0 + 7200.0), FakeStack()
    inputs = stack.inputs()
    inputs.trusted = False
    runner.step(T0 + 7200.0, inputs)
    assert runner.state['state'] == 'waiting' and 'not trusted' in runner.state['reason']
    runner.step(T0 + 7201.0, stack.inputs())
    assert runner.state['state'] == 'done'


def test_records_name_the_boot_and_steady_time_and_a_cast_never_ends_before_it_starts():
    runner, stack = MissionRunner(mission(), T0 - 10.0), FakeStack(duration=20.0)
    real = T0 - 10.0
    while real < T0 + 60.0:
        inputs = stack.inputs()
        inputs.boot = 'boot-a'
        # The wall clock steps back 15 min mid-cast: the duration is steady time.
        now = real - (900.0 if real > T0 + 5.0 else 0.0)
        stack.take(now, runner.step(now, inputs))
        real += 0.5
        stack.steady += 0.5
    done = runner.state['recent'][0]
    assert done['result'] == 'done' and done['boot'] == 'boot-a'
    assert 20.0 <= done['duration'] <= 21.0 and cast_slots(stack) == [0]


def test_kept_progress_of_an_older_version_counts_every_slot_before_next_as_ran():
    runner = MissionRunner(mission(count=10), T0 - 1.0)
    run(runner, FakeStack(), T0 - 1.0, T0 + 30.0)
    new_keys = ('ran', 'missed', 'runs', 'seen', 'clock')
    old = {k: v for k, v in runner.progress().items() if k not in new_keys}
    again = MissionRunner(mission(count=10), T0 - 1000.0, old)
    assert again.state['ran'] == [[0, 0]] and again.state['seen'] < 0
