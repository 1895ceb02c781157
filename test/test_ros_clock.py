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

"""
The mission node when the clock lies, as a process under libfaketime (only the wall clock moved).

Debian's ``faketime`` (``scripts/test.sh`` installs it): ``LD_PRELOAD`` of libfaketime with
``FAKETIME_DONT_FAKE_MONOTONIC=1``, so steady time stays real, as on a buoy whose clock NTP
steps. Marked ``ros``: it starts the mission node.
"""

import datetime
import glob
import json
import re
import time

import pytest
from tether_mpc.io.state_store import read_state
from tether_mpc.stack import Stack

pytestmark = pytest.mark.ros

CAST = {'start_depth': 0.0, 'segments': [{'depth': 1.0, 'hold_time': 2.0}, {'depth': 0.0}]}
LIBFAKETIME = sorted(glob.glob('/usr/lib/*/faketime/libfaketime.so.1'))


def faked(offset):
    """Return the environment that moves a process's wall clock (only) by ``offset``."""
    if not LIBFAKETIME:
        pytest.skip('libfaketime is not installed (scripts/test.sh installs the faketime '
                    'package)')
    return {'LD_PRELOAD': LIBFAKETIME[0], 'FAKETIME': offset,
            'FAKETIME_DONT_FAKE_MONOTONIC': '1'}


def utc_text(seconds):
    return datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc).strftime(
        '%Y-%m-%dT%H:%M:%SZ')


def kept_when(path, condition, timeout=20.0):
    """Return the mission's state file once ``condition(state)`` holds (waited for)."""
    deadline = time.monotonic() + timeout
    state = None
    while time.monotonic() < deadline:
        state, _ = read_state(path)
        if state and state.get('progress') and condition(state):
            return state
        time.sleep(0.1)
    raise AssertionError(f'not kept within {timeout:g} s: {json.dumps(state)[:600]}')


def mission_stack(folder, tmp_path, count, env=None, source='trusted'):
    return Stack(folder, '/clock', nodes=('mission',), env=env,
                 sets=[f'mission.mission_file={tmp_path / "mission.yaml"}',
                       f'mission.state_dir={tmp_path / "state"}',
                       f'mission.clock_source={source}'])


def write_mission(tmp_path, count):
    start = time.time() + 3600.0  # the first slot in an hour: nothing casts in the test
    mission = {'name': 'ten casts', 'start': utc_text(start), 'interval': 600,
               'count': count, 'casts': [{'plan': CAST}]}
    (tmp_path / 'mission.yaml').write_text(json.dumps(mission))  # JSON is YAML
    return start


def test_booted_a_year_ahead_the_mission_is_not_used_up_once_the_clock_is_right(
        stacks, tmp_path):
    write_mission(tmp_path, 10)
    state = tmp_path / 'state' / 'mission.json'
    # A year ahead: every slot of the mission looks past, and it ends done with no cast.
    ahead = mission_stack(tmp_path / 'run1', tmp_path, 10, faked('+365d'))
    stacks.append(ahead)
    kept = kept_when(state, lambda s: s['progress']['state'] == 'done')
    assert kept['progress']['counts']['done'] == 0
    assert kept['progress']['seen'] > time.time() + 300 * 86400.0
    ahead.stop()
    # The clock right again, and the node restarted: the ten slots are all to come.
    right = mission_stack(tmp_path / 'run2', tmp_path, 10)
    stacks.append(right)
    kept = kept_when(state, lambda s: s['progress']['state'] == 'waiting')
    assert kept['progress']['next'] == 0 and kept['progress']['counts']['missed'] == 0
    assert kept['progress']['clock'][-1]['event'] == 'clock_back'
    assert abs(kept['progress']['seen'] - time.time()) < 60.0
    assert 'the clock went back' in right.log('mission')
    assert re.search(r'the schedule moves back from slot \d+ to slot 0', right.log('mission'))


def test_booted_at_2000_with_clock_source_system_plans_from_the_kept_trusted_time(
        stacks, tmp_path):
    start = write_mission(tmp_path, 10)
    state = tmp_path / 'state' / 'mission.json'
    right = mission_stack(tmp_path / 'run1', tmp_path, 10)
    stacks.append(right)
    kept = kept_when(state, lambda s: 'clock' in s)  # the trusted time kept, for a reboot
    assert abs(kept['clock']['utc'] - time.time()) < 60.0
    right.stop()
    # The wall clock at 2000 and not synchronised (this machine's adjtimex says so; a buoy
    # before NTP): the mission plans from steady time since the kept trusted time instead.
    wrong = mission_stack(tmp_path / 'run2', tmp_path, 10, faked('@2000-01-01 00:00:00'),
                          source='system')
    stacks.append(wrong)

    def said():
        return 'clock_source system:' in wrong.log('mission')
    deadline = time.monotonic() + 20.0
    while not said() and time.monotonic() < deadline:
        time.sleep(0.1)
    log = wrong.log('mission')
    if 'wall clock trusted (system)' in log:
        # This machine says its clock is synchronised, so the faked 2000 is believed: the
        # clock went back, and the mission, nothing run yet, stays at its first slot.
        kept = kept_when(state, lambda s: s['progress']['clock'])
        assert kept['progress']['state'] == 'waiting' and kept['progress']['next'] == 0
        assert 'the schedule stays at slot 0' in wrong.log('mission')
        return
    assert 'steady time since the last trusted time (this boot)' in log, log
    assert '2000-01-01' not in log.split('clock_source system:')[1].splitlines()[0]
    before = kept['clock']['steady']
    kept = kept_when(state, lambda s: s['clock']['steady'] > before)  # kept by the 2nd run
    assert abs(kept['clock']['utc'] - time.time()) < 60.0
    assert kept['progress']['state'] == 'waiting' and kept['progress']['next'] == 0
    assert kept['progress']['seen'] < start
    assert 'went back' not in log
