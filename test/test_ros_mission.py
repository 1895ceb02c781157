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

"""The mission node on the running stack: casts on time, once each, stopped when asked."""

import json
from pathlib import Path
import subprocess
import time

import pytest
from std_msgs.msg import Float64
from std_msgs.msg import String
from tether_mpc.core.cast_state import parse_cast_state
from tether_mpc.core.mission import utc_text
from tether_mpc.io.daily import read_holds
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import ros_env
from tether_mpc.stack import scaled

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
MOVE = 1.5  # s down, s up


def cast(hold):
    return (f'{{start_depth: 0.0, segments: [{{depth: 0.2, move_time: {MOVE}, hold_time: '
            f'{hold:.1f}}}, {{depth: 0.0, move_time: {MOVE}}}]}}')


def send(namespace, *args):
    return subprocess.run(['bash', str(ROOT / 'scripts' / 'send.sh'), '--namespace',
                           namespace, *args], env=ros_env(), capture_output=True, text=True,
                          timeout=scaled(60))


def test_a_mission_runs_each_cast_once_on_time_and_stops_after_the_current_cast(
        start_stack, tmp_path):
    stack, probe = start_stack('/mission_test',
                               sets=[f'mission.state_dir={tmp_path / "state"}',
                                     f'mission.data_dir={tmp_path / "data"}'])
    stack.start('mission')
    states = probe.record(String, 'cast_state', LATCHED_QOS,
                          lambda m: (time.time(), parse_cast_state(m.data)))
    missions = probe.record(String, 'mission_state', LATCHED_QOS, lambda m: json.loads(m.data))
    depths = probe.record(Float64, 'depth', SENSOR_QOS)
    mission_pub = probe.publisher(String, 'mission', COMMAND_QOS)
    # The stack up: a depth to start from, the planner, and the mission node listening.
    assert probe.spin_until(lambda: depths and states and missions
                            and mission_pub.get_subscription_count() >= 1, 30.0), \
        stack.log('mission')[-2000:]
    # Slot 1's cast holds long enough for send.sh (a new process: rclpy, discovery) to reach
    # the mission node while it runs, on a slow machine too: the stop is sent in that hold.
    hold = scaled(12.0)
    first = round(time.time() + scaled(5.0), 3)  # send.sh has taken the mission by then
    slots = [first, first + 6.0, first + 6.0 + 2 * MOVE + hold + 3.0]
    path = tmp_path / 'mission.yaml'
    times = ', '.join(f'"{utc_text(slot)}"' for slot in slots)
    path.write_text(f'name: quick\ntimes: [{times}]\nstart_window: 2\n'
                    f'casts:\n  - plan: {cast(0.5)}\n  - plan: {cast(hold)}\n')
    taken = send('mission_test', '--mission', str(path))
    assert taken.returncode == 0, taken.stdout + taken.stderr
    answer = json.loads(next(line for line in taken.stdout.splitlines() if line.startswith('{')))
    assert answer['accepted'] and answer['next_slot'] == 0 and answer['slots'] == 3

    def started():
        """Return the wall time each plan was first seen moving, by plan number."""
        first = {}
        for _, (received, state) in states:
            if state['state'] == 'moving' and state['source'] == 'cast_plan':
                first.setdefault(state['plan'], received)
        return sorted(first.values())

    def holding_second_cast():
        return len(started()) >= 2 and states[-1][1][1]['state'] == 'holding'

    # Slot 1 holding: ask for the stop; the mission ends after this cast.
    assert probe.spin_until(holding_second_cast, slots[1] - time.time() + 10.0), \
        stack.log('mission')[-3000:]
    stopped = send('mission_test', '--stop-mission')
    assert stopped.returncode == 0, stopped.stdout + stopped.stderr
    assert 'stops after the current cast (slot 1)' in stopped.stdout
    assert probe.spin_until(lambda: missions[-1][1]['state'] == 'stopped', hold + 15.0), \
        missions[-1][1]
    final = missions[-1][1]
    assert final['counts']['done'] == 2 and final['current'] is None
    assert final['last']['slot'] == 1 and final['last']['result'] == 'done'
    # Slot 2's time comes and goes: nothing runs.
    probe.spin_for(max(0.0, slots[2] + 1.0 - time.time()))
    begun = started()
    assert len(begun) == 2, begun
    # On time: within 1.2 s of the slot, stretched on a slow machine (held with a CPU burner on
    # one of two cores beside the suite, scripts/test.sh --under-load).
    for slot, seen in zip(slots, begun):
        assert -0.05 < seen - slot < scaled(1.2), (seen - slot, stack.log('mission')[-2000:])
    log = stack.log('mission')
    assert 'slot 0: done' in log and 'slot 1: done' in log and 'slot 2' not in log
    # Each cast's hold, from hold_event, in the day's files.
    assert final['holds'] == 2
    holds = [hold for day in sorted((tmp_path / 'data').iterdir()) for hold in read_holds(day)]
    assert len(holds) == 2 and all(abs(hold['target_depth'] - 0.2) < 1e-9 for hold in holds)
    kept = json.loads((tmp_path / 'state' / 'mission.json').read_text())['state']
    assert kept['progress']['state'] == 'stopped' and kept['progress']['next'] == 2
