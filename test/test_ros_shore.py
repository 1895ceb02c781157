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
A fleet over MQTT: two buoy stacks, each with its shore_link, one broker, one shore log.

Casts commanded from shore on each buoy, hostile commands refused with a reason and moving
nothing, a broker restart and a ``kill -9`` of one shore_link during the casts; afterwards
every message each buoy wrote to its outbox is in the log or still in its outbox, none twice.
These start node processes (DDS on localhost) and a real Mosquitto; they are marked ``ros``.
"""

import json
import math
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
from std_msgs.msg import Float64
from std_msgs.msg import String
from tether_mpc.core.shore_protocol import command_payload
from tether_mpc.core.shore_protocol import missing
from tether_mpc.io.mqtt import CONNECTED
from tether_mpc.io.mqtt import MESSAGE
from tether_mpc.io.mqtt import MqttLink
from tether_mpc.io.mqtt import read_secret
from tether_mpc.io.mqtt import SUBSCRIBED
from tether_mpc.io.outbox import Outbox
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.stack import NODES
from tether_mpc.stack import scaled
from tether_mpc.tools.broker import Broker
from tether_mpc.tools.shore import read_log

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
BENCH = str(ROOT / 'config' / 'bench.yaml')
HOST = '127.0.0.1'
CAST = """\
start_depth: 0.0
segments:
  - {depth: 0.5, move_time: 3.0, hold_time: 2.0}
  - {depth: 0.0, move_time: 3.0}
"""


def shore(broker, user, *args, timeout=60):
    return subprocess.run([sys.executable, '-m', 'tether_mpc.tools.shore', '--host', HOST,
                           '--port', str(broker.port), '--ca', broker.ca, '--user', user,
                           '--password-file', broker.secret(user), *args],
                          capture_output=True, text=True, timeout=scaled(timeout))


def wait(condition, timeout, probe=None):
    """Wait until ``condition()``; return whether it came (spinning ``probe`` meanwhile)."""
    deadline = time.monotonic() + scaled(timeout)
    while time.monotonic() < deadline:
        if condition():
            return True
        if probe is not None:
            probe.spin_for(0.1)
        else:
            time.sleep(0.1)
    return bool(condition())


def waiting(path):
    """Return the sequence numbers waiting in an outbox file (its node may be running)."""
    box = Outbox(path, capacity=100000)
    try:
        return {row[1] for row in box.pending(100000)}
    finally:
        box.close()


def logged(folder, buoy):
    return read_log(folder).get(buoy, [])


def cast_done(folder, buoy):
    return any(m['kind'] == 'telemetry' and m.get('cast') == 'done' and m.get('plan') == 1
               for m in logged(folder, buoy))


def operator_link(broker, buoy):
    link = MqttLink('test-operator', HOST, broker.port, broker.ca, 'operator',
                    read_secret(broker.secret('operator')), reconnect=(0.1, 1.0),
                    subscriptions=(f'tether/{buoy}/reply',))
    link.start()
    link.wait_for(lambda seen: any(kind == CONNECTED for kind, _ in seen)
                  and any(kind == SUBSCRIBED for kind, _ in seen), 10.0)
    return link


def replies_to(link, count):
    """Return the next ``count`` live replies (retained ones from before are skipped)."""
    found = []

    def enough(seen):
        found.extend(json.loads(detail[1]) for kind, detail in seen
                     if kind == MESSAGE and not detail[2])
        seen.clear()
        return len(found) >= count
    link.wait_for(enough, 20.0)
    return found


def test_a_fleet_commanded_and_logged_over_mqtt_losing_nothing(stacks, start_stack, tmp_path):
    broker = Broker(tmp_path / 'broker', buoys=('b1', 'b2'), operators=('operator',),
                    readers=('shore',)).start()
    log_dir = tmp_path / 'log'
    log = subprocess.Popen([sys.executable, '-m', 'tether_mpc.tools.shore', '--host', HOST,
                            '--port', str(broker.port), '--ca', broker.ca, '--user', 'shore',
                            '--password-file', broker.secret('shore'), 'log', str(log_dir)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    cast = tmp_path / 'cast.yaml'
    cast.write_text(CAST)
    runs = {}
    try:
        for buoy in ('b1', 'b2'):
            sets = [f'shore_link.mqtt_port={broker.port}',
                    f'shore_link.mqtt_ca_file={broker.ca}',
                    f'shore_link.mqtt_password_file={broker.secret(buoy)}',
                    f'shore_link.outbox_path={tmp_path / (buoy + ".sqlite3")}',
                    'shore_link.telemetry_period=0.5', 'shore_link.reconnect_max=1.0']
            runs[buoy] = start_stack(f'/{buoy}', nodes=NODES + ('shore_link',), params=[BENCH],
                                     sets=sets, one_process=True)
        for buoy, (stack, _) in runs.items():
            assert wait(lambda: logged(log_dir, buoy)
                        or stack.processes['shore_link'].poll() is not None, 60.0)
            assert logged(log_dir, buoy), stack.log('shore_link')
        stack1, probe1 = runs['b1']
        states = probe1.record(String, 'cast_state', LATCHED_QOS)
        fleet = shore(broker, 'shore', 'fleet', '--json', '--wait', '1')
        assert fleet.returncode == 0, fleet.stderr
        assert {name: row['link'] for name, row in json.loads(fleet.stdout).items()} == {
            'b1': 'online', 'b2': 'online'}

        # What no node would publish reaches shore_link over ROS too: refused, and it stays up
        # (a NaN in the telemetry would make its JSON unencodable and end the node).
        setpoint = probe1.publisher(Float64, 'depth_setpoint', COMMAND_QOS)
        status = probe1.publisher(String, 'controller_status', LATCHED_QOS)
        assert probe1.wait_for_subscriber(setpoint) and probe1.wait_for_subscriber(status)
        setpoint.publish(Float64(data=math.nan))
        status.publish(String(data='{"state": "running", "command_hz": NaN}'))
        assert wait(lambda: 'depth_setpoint refused' in stack1.log('shore_link'), 10.0, probe1)
        heard = len(logged(log_dir, 'b1'))
        assert wait(lambda: len(logged(log_dir, 'b1')) > heard + 2, 10.0, probe1)
        assert stack1.processes['shore_link'].poll() is None

        # Hostile commands: each refused with its reason, before anything reaches ROS.
        operator = operator_link(broker, 'b1')
        now = time.time()
        hostile = [
            (b'{"not json', 'not JSON'),
            (command_payload('operator', 5, now, 'depth', depth='3'), 'expected a number'),
            (b'{"sender": "operator", "seq": 6, "time": %f, "command": "depth", "depth": 1,'
             b' "pad": "%s"}' % (now, b'x' * 20000), 'more than the 16384 accepted'),
            (command_payload('operator', 7, now - 300.0, 'depth', depth=0.3), 'stale'),
            (command_payload('operator', 8, now, 'depth', depth=40.0), 'past the maximum'),
            (command_payload('operator', 8, now, 'depth', depth=0.3), 'replayed'),
            (command_payload('operator', 3, now, 'depth', depth=0.3), 'reordered'),
        ]
        for payload, _ in hostile:
            operator.publish('tether/b1/cmd', payload)
        answers = replies_to(operator, len(hostile))
        operator.stop()
        assert [a['accepted'] for a in answers] == [False] * len(hostile), (
            answers, stack1.log('shore_link'))
        for answer, (_, reason) in zip(answers, hostile):
            assert reason in answer['reason'], answer
        assert wait(lambda: states, 10.0, probe1)
        assert all(json.loads(text)['plan'] == 0 for _, text in states)  # nothing moved

        # A cast from shore on each buoy; a refusal through the tool says why.
        far = shore(broker, 'operator', 'send', 'b2', '--depth', '40')
        assert far.returncode == 1 and 'refused depth: outside the envelope' in far.stderr
        for buoy in runs:
            sent = shore(broker, 'operator', 'send', buoy, '--cast', str(cast))
            assert sent.returncode == 0, sent.stderr + runs[buoy][0].log('shore_link')
            assert json.loads(sent.stdout.splitlines()[-1])['answer']['plan'] == 1
        # During the casts: an outage, in which b2's shore_link is killed with messages queued
        # and started again; then a broker restart.
        broker.stop()
        assert wait(lambda: all(len(waiting(tmp_path / f'{buoy}.sqlite3')) >= 3
                                for buoy in runs), 20.0)
        stack2 = runs['b2'][0]
        stack2.kill('shore_link')
        queued = waiting(tmp_path / 'b2.sqlite3')
        stack2.start('shore_link')
        broker.start()
        broker.restart()
        for buoy in runs:
            assert wait(lambda: cast_done(log_dir, buoy), 60.0), runs[buoy][0].log('shore_link')
        events = [m['event'] for m in logged(log_dir, 'b1') if m['kind'] == 'event']
        assert 'hold_begun' in events and 'hold_ended' in events
        ended = next(m for m in logged(log_dir, 'b1') if m.get('event') == 'hold_ended')
        assert ended['target'] == 0.5 and ended['scores']['n'] > 10
        assert ended['scores']['max_abs'] < 0.1
    finally:
        for buoy in runs:
            runs[buoy][0].stop()
        log.send_signal(signal.SIGINT)
        try:
            log.wait(timeout=scaled(20))
        except subprocess.TimeoutExpired:  # seen once on a loaded machine: not left running
            log.kill()
            log.wait()
            raise
        finally:
            broker.stop()
    # Everything each buoy wrote to its outbox is in the log, or still waits in the outbox.
    for buoy in runs:
        box = Outbox(tmp_path / f'{buoy}.sqlite3', capacity=100000)
        left = {row[1] for row in box.pending(100000)}
        seqs = [m['seq'] for m in logged(log_dir, buoy)]
        assert len(seqs) == len(set(seqs)), 'a message was logged twice'
        assert set(seqs) | left == set(range(1, box.last_seq + 1)), missing(seqs)
        assert box.dropped == 0
        box.close()
    assert queued <= {m['seq'] for m in logged(log_dir, 'b2')}
