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
Unattended: a mission of three casts, every process killed in the second, the stack restarted.

The issue's "done when": the payload brought to the safe state, no cast run twice, the third
cast on time, every hold in the day's files. Marked ``ros``: it starts node processes.
"""

import datetime
import json
from pathlib import Path
import signal
import subprocess
import time

import pytest
from std_msgs.msg import Float64
from std_msgs.msg import String
from tether_mpc.core.cast_state import parse_cast_state
from tether_mpc.core.holds import parse_hold_event
from tether_mpc.io.daily import read_holds
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import RESULT_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import NODES
from tether_mpc.stack import Probe
from tether_mpc.stack import ros_env
from tether_mpc.stack import scaled
from tether_mpc.stack import Stack

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
BENCH = str(ROOT / 'config' / 'bench.yaml')
INTERVAL = 20.0    # s between the mission's casts
FIRST = 8.0        # s from now to the first cast: the stack starts meanwhile
CAST = {'start_depth': 0.0, 'segments': [
    {'depth': 1.2, 'hold_time': 4.0, 'settle': {'tolerance': 0.05, 'time': 1.0}},
    {'depth': 0.0}]}


def utc_text(seconds):
    return datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc).strftime(
        '%Y-%m-%dT%H:%M:%S.%fZ')


def send(namespace, *args):
    return subprocess.run(['bash', str(ROOT / 'scripts' / 'send.sh'), '--namespace', namespace,
                           *args], env=ros_env(), capture_output=True, text=True,
                          timeout=scaled(60))


class Watch:
    """What the test hears, each message with its wall-clock (UTC) time of receipt."""

    def __init__(self, probe):
        self.probe = probe
        self.casts, self.holds, self.missions, self.true_depth = [], [], [], []
        node = probe.node
        node.create_subscription(String, 'cast_state', self._cast, LATCHED_QOS)
        node.create_subscription(String, 'hold_event', self._hold, RESULT_QOS)
        node.create_subscription(String, 'mission_state', self._mission, LATCHED_QOS)
        node.create_subscription(Float64, 'sim/true_depth',
                                 lambda m: self.true_depth.append((time.time(), m.data)),
                                 SENSOR_QOS)

    def _cast(self, message):
        self.casts.append((time.time(), parse_cast_state(message.data)))

    def _hold(self, message):
        event = parse_hold_event(message.data)
        if event['event'] == 'hold':
            self.holds.append(event)

    def _mission(self, message):
        self.missions.append((time.time(), json.loads(message.data)))

    def plan_starts(self, since=0.0):
        """Return ``{plan number: (UTC time it was first heard, source)}`` since ``since``."""
        starts = {}
        for at, state in self.casts:
            if at >= since and state['plan'] and state['plan'] not in starts:
                starts[state['plan']] = (at, state['source'])
        return starts

    def done(self, plan):
        return any(s['plan'] == plan and s['state'] == 'done' for _, s in self.casts)


def start(folder, namespace, sets):
    return Stack(folder, namespace, nodes=(*NODES, 'recorder', 'mission'), params=[BENCH],
                 sets=sets)


def kill_everything(stack):
    """SIGKILL every process at once: what a power cut leaves."""
    for process in stack.processes.values():
        process.send_signal(signal.SIGKILL)
    for process in stack.processes.values():
        process.wait(timeout=scaled(10))


def test_a_mission_survives_every_process_killed_mid_cast(stacks, tmp_path):
    namespace = '/unattended'
    state, data, bags = tmp_path / 'state', tmp_path / 'data', tmp_path / 'bags'
    sets = [f'/**.state_dir={state}', f'mission.data_dir={data}',
            f'recorder.output={bags}', 'recorder.split=cast',
            'trajectory_publisher.restart_action=surface',
            'trajectory_publisher.restart_speed=0.3']
    stack = start(tmp_path / 'run1', namespace, sets)
    stacks.append(stack)
    probe = Probe(namespace)
    stacks.append(probe)
    watch = Watch(probe)
    assert probe.spin_until(lambda: watch.true_depth and watch.missions, 20.0)

    first = time.time() + FIRST
    mission = {'name': 'three casts', 'start': utc_text(first), 'interval': INTERVAL,
               'count': 3, 'casts': [{'plan': CAST}], 'on_failure': 'skip',
               'start_window': 5.0}
    (tmp_path / 'mission.yaml').write_text(json.dumps(mission))  # JSON is YAML
    sent = send('unattended', '--mission', str(tmp_path / 'mission.yaml'))
    assert sent.returncode == 0, sent.stderr + sent.stdout
    slots = [first + k * INTERVAL for k in range(3)]

    # The second cast, well under way: at depth. Then everything dies at once.
    def second_cast_at_depth():
        starts = [p for p, (at, _) in watch.plan_starts().items() if at > slots[1] - 1.0]
        return starts and watch.true_depth[-1][1] > 0.8
    assert probe.spin_until(second_cast_at_depth, slots[1] - time.time() + 15.0)
    killed = time.time()
    kill_everything(stack)
    depth_at_kill = watch.true_depth[-1][1]

    # The water keeps the payload where it was: the simulated one starts there again.
    stack = start(tmp_path / 'run2', namespace,
                  sets + [f'sim_plant.initial_depth={depth_at_kill}'])
    stacks.append(stack)
    probe.spin_until(lambda: False, 0.0)

    # Safe state: a recovery plan brings the payload up slowly, and says why.
    def recovered():
        return any(source.startswith('restart recovery') and watch.done(plan)
                   for plan, (at, source) in watch.plan_starts(killed).items())
    assert probe.spin_until(recovered, slots[2] - time.time())
    assert watch.true_depth[-1][1] < 0.15, (depth_at_kill, watch.true_depth[-1])
    assert 'restart recovery' in stack.log('trajectory_publisher')

    # The third cast on time, then the mission done.
    def third_done():
        return any(at > slots[2] - 1.0 and watch.done(plan) and source == 'cast_plan'
                   for plan, (at, source) in watch.plan_starts(killed).items())
    assert probe.spin_until(third_done, slots[2] - time.time() + 20.0)
    cast_plans = [(at, plan) for plan, (at, source) in watch.plan_starts().items()
                  if source == 'cast_plan']
    assert len(cast_plans) == 3, cast_plans  # no cast twice
    assert abs(cast_plans[2][0] - slots[2]) < 1.5, (cast_plans, slots)
    assert abs(cast_plans[0][0] - slots[0]) < 1.5, (cast_plans, slots)
    assert probe.spin_until(lambda: watch.missions[-1][1]['state'] == 'done', 10.0)
    final = watch.missions[-1][1]
    assert final['counts'] == {'done': 2, 'failed': 0, 'missed': 0, 'skipped': 0,
                               'interrupted': 1}, final
    assert final['last']['slot'] == 2 and final['last']['result'] == 'done', final
    shown = send('unattended', '--mission-state')  # what a person on the buoy would look at
    assert shown.returncode == 0 and json.loads(shown.stdout)['counts'] == final['counts']

    # Every hold heard is in the day's files, the CSV and the NetCDF alike.
    day = datetime.datetime.fromtimestamp(first, datetime.timezone.utc).strftime('%Y-%m-%d')
    heard = {(h['plan'], h['segment'], round(h['start'], 2)) for h in watch.holds}
    for kept in (read_holds(data / day / 'holds.csv'), read_holds(data / day / 'holds.nc')):
        assert heard == {(h['plan'], h['segment'], round(h['start'], 2)) for h in kept}
    plans = {plan for plan, _, _ in heard}
    assert cast_plans[0][1] in plans and cast_plans[2][1] in plans, (heard, cast_plans)
    # The recorder: a bag per cast in the day's folder; the killed one kept to its last flush.
    cast_bags = sorted(p.name for p in (bags / day).iterdir())
    assert all(any(f'-plan{plan}-n' in name for name in cast_bags)
               for _, plan in cast_plans), (cast_bags, cast_plans)
