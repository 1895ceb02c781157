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
Commands over real DDS: each one confirmed or the sender says not; hostile ones refused.

Also the planner's side of a safety hold: paused while latched, resumed from where the payload
is. These start node processes; they are marked ``ros``.
"""

import json
import math
from pathlib import Path
import subprocess

import pytest
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Bool
from std_msgs.msg import Empty
from std_msgs.msg import Float64
from std_msgs.msg import String
from tether_mpc.core.cast_state import PAUSED
from tether_mpc.core.trajectory import DONE
from tether_mpc.core.trajectory import MOVING
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import COMMAND_QUEUE_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import executable
from tether_mpc.stack import last
from tether_mpc.stack import Probe
from tether_mpc.stack import ros_env
from tether_mpc.stack import scaled

pytestmark = pytest.mark.ros

RHO_G = 1029.0 * 9.80665
SURFACE = 101325.0
ROOT = Path(__file__).resolve().parents[1]
BENCH = str(ROOT / 'config' / 'bench.yaml')


def send_command(namespace, *args, timeout=60):
    """Run winch_command; return the finished process (stdout, stderr as text)."""
    return subprocess.run([executable('winch_command'), *args, '--ros-args', '-r',
                           f'__ns:={namespace}'], env=ros_env(), capture_output=True,
                          text=True, timeout=scaled(timeout))


def answer_of(process):
    """Return the node's answer that winch_command printed."""
    return json.loads(next(line for line in process.stdout.splitlines()
                           if line.startswith('{')))


def answers_to(results, command):
    return [answer for _, answer in results if answer['command'] == command]


def warm_up(probe, depth, command, results, target):
    """Publish a depth and a command until the planner has taken one (the graph is up)."""
    def taken():
        depth.publish(Float64(data=0.0))
        command.publish(Float64(data=target))
        probe.spin_for(0.1)
        return any(a['accepted'] for a in answers_to(results, 'depth_command'))
    assert probe.spin_until(taken, 10.0)


def test_each_command_is_confirmed_or_refused_with_the_reason_and_a_tare_at_depth_is_refused(
        stacks, start_stack, tmp_path, one_process):
    stack, probe = start_stack('/send_test', params=[BENCH], one_process=one_process)
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    assert probe.spin_until(lambda: true_depth, 10.0)

    done = send_command('/send_test', '--depth', '1.0', '--wait')
    assert done.returncode == 0, done.stderr
    assert answer_of(done)['accepted'] and answer_of(done)['value'] == 1.0
    assert 'done segment 1/1' in done.stdout

    refused = send_command('/send_test', '--depth', '40')
    assert refused.returncode == 1
    assert 'refused depth_command' in refused.stderr and 'outside 0 .. 10 m' in refused.stderr

    # The case: a tare with the payload a metre down was taken as the surface.
    at_depth = send_command('/send_test', '--tare')
    assert at_depth.returncode == 1, at_depth.stdout
    assert 'tare_max_cable_out' in at_depth.stderr
    assert 'tared:' not in stack.log('depth_sensor')

    assert send_command('/send_test', '--depth', '0', '--wait').returncode == 0
    at_surface = send_command('/send_test', '--tare')
    assert at_surface.returncode == 0, at_surface.stderr
    assert answer_of(at_surface)['accepted'] and answer_of(at_surface)['count'] == 2

    stopped = subprocess.run(['bash', str(ROOT / 'scripts' / 'send.sh'), '--namespace',
                              'send_test', '--stop'], env=ros_env(), capture_output=True,
                             text=True, timeout=scaled(60))
    assert stopped.returncode == 0, stopped.stderr
    assert 'operator stop' in answer_of(stopped)['holding']
    released = send_command('/send_test', '--release')
    assert released.returncode == 0, released.stderr
    assert 'operator stop' in answer_of(released)['released']


def test_a_sender_without_an_answer_or_a_listener_exits_1(stacks, tmp_path):
    # A stand-in that listens to tare like depth_sensor but never answers (a lost command).
    mute = Probe('/mute_test', name='depth_sensor')
    stacks.append(mute)
    mute.node.create_subscription(Empty, 'tare', lambda message: None, COMMAND_QOS)
    mute.publisher(String, 'command_result', COMMAND_QOS)
    # The sender's wait covers discovering the stand-in too: stretched on a slow machine.
    wait = f'{scaled(3.0):g}'
    sender = subprocess.Popen([executable('winch_command'), '--tare', '--timeout', wait,
                               '--ros-args', '-r', '__ns:=/mute_test'], env=ros_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stacks.append(sender)
    while sender.poll() is None:
        mute.spin_for(0.1)  # the stand-in must be discoverable while the sender waits
    assert sender.returncode == 1
    errors = sender.stderr.read()
    assert f'no answer from depth_sensor in {wait} s' in errors, errors

    nobody = send_command('/nobody_here', '--depth', '1.0', '--timeout', '2')
    assert nobody.returncode == 1 and 'does not listen' in nobody.stderr


def test_tares_in_a_row_are_each_taken_and_confirmed(start_stack, tmp_path):
    stack, probe = start_stack('/tare_test',
                               nodes=('sim_plant', 'stepper_pfm', 'depth_sensor'))
    depths = probe.record(Float64, 'depth', SENSOR_QOS)
    assert probe.spin_until(lambda: depths, 10.0)
    counts = []
    for _ in range(3):  # each sender is a new process: a new match, the same answers
        sent = send_command('/tare_test', '--tare')
        assert sent.returncode == 0, sent.stderr
        counts.append(answer_of(sent)['count'])
    assert counts == [1, 2, 3]
    assert stack.log('depth_sensor').count('tared: surface pressure') == 3


def test_wait_ends_with_exit_1_when_the_stack_goes_away(stacks, start_stack, tmp_path,
                                                        one_process):
    stack, probe = start_stack('/gone_test', params=[BENCH], one_process=one_process)
    states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    assert probe.spin_until(lambda: true_depth, 10.0)
    sender = subprocess.Popen([executable('winch_command'), '--depth', '8', '--wait',
                               '--ros-args', '-r', '__ns:=/gone_test'], env=ros_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stacks.append(sender)
    assert probe.spin_until(lambda: last(states, {}).get('state') == MOVING, 20.0)
    stack.stop()
    _, errors = sender.communicate(timeout=scaled(30))
    assert sender.returncode == 1
    assert 'trajectory_publisher went away' in errors


def test_a_flood_of_depth_commands_is_answered_in_full_and_the_newest_runs(start_stack, tmp_path):
    stack, probe = start_stack('/flood_test', nodes=('trajectory_publisher',))
    results = probe.record(String, 'command_result', COMMAND_QUEUE_QOS,
                           lambda m: json.loads(m.data))
    states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QUEUE_QOS)
    assert probe.wait_for_subscriber(command)

    warm_up(probe, depth, command, results, 0.5)
    before = len(answers_to(results, 'depth_command'))
    targets = [1.0 + (i % 400) * 0.01 for i in range(10000)]
    for start_index in range(0, len(targets), 10):  # 1000 a second
        for target in targets[start_index:start_index + 10]:
            command.publish(Float64(data=target))
        probe.spin_for(0.01)
    assert probe.spin_until(
        lambda: len(answers_to(results, 'depth_command')) == before + len(targets), 60.0)
    flood = answers_to(results, 'depth_command')[before:]
    # Every command answered once, in order; none dropped without a word.
    assert [a['count'] for a in flood] == list(range(before + 1, before + len(targets) + 1))
    assert [a['value'] for a in flood] == targets
    superseded = [a for a in flood if not a['accepted']]
    assert all('superseded' in a['reason'] for a in superseded)
    assert flood[-1]['accepted']  # the newest runs
    assert probe.spin_until(lambda: last(states, {}).get('target_depth') == targets[-1], 5.0)
    if superseded:
        assert 'superseded by a newer one' in stack.log('trajectory_publisher')


def alias_bomb():
    """Return a cast plan of about 600 bytes whose hold_time expands to 9**9 list items."""
    lines = ['a0: &a0 [x, x, x, x, x, x, x, x, x]']
    for level in range(1, 9):
        lines.append(f'a{level}: &a{level} [' + ', '.join([f'*a{level - 1}'] * 9) + ']')
    lines.append('segments: [{depth: 1.0, hold_time: *a8}]')
    return '\n'.join(lines)


def huge_plan():
    """Return a valid plan of 200,001 segments (about 8 MB of JSON)."""
    segments = [{'depth': 1.0 + (i % 2), 'move_time': 5.0} for i in range(200001)]
    return json.dumps({'start_depth': 0.0, 'segments': segments})


def test_hostile_commands_and_readings_are_refused_and_the_nodes_stay_up(start_stack, tmp_path):
    stack, probe = start_stack('/hostile_test',
                               nodes=('trajectory_publisher', 'depth_sensor'))
    results = probe.record(String, 'command_result', COMMAND_QUEUE_QOS,
                           lambda m: json.loads(m.data))
    setpoints = probe.record(Float64, 'depth_setpoint', COMMAND_QOS)
    depths = probe.record(Float64, 'depth', SENSOR_QOS)
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    cast = probe.publisher(String, 'cast_plan', COMMAND_QOS)
    safety = probe.publisher(String, 'winch/safety', LATCHED_QOS)
    pressure = probe.publisher(FluidPressure, 'pressure', SENSOR_QOS)
    assert probe.wait_for_subscriber(command) and probe.wait_for_subscriber(cast)

    def answered(publisher, message, what):
        """Send; wait for its answer; check the setpoints still come after it."""
        seen = len(answers_to(results, what))
        publisher.publish(message)
        assert probe.spin_until(lambda: len(answers_to(results, what)) > seen, 20.0), message
        flowing = len(setpoints)
        assert probe.spin_until(lambda: len(setpoints) > flowing + 5, 5.0), message
        return answers_to(results, what)[-1]

    warm_up(probe, depth, command, results, 0.0)
    # The crashes and hangs: a denormal move, then a move back; a 1e-300 s move.
    answered(command, Float64(data=1e-320), 'depth_command')
    answered(command, Float64(data=0.0), 'depth_command')
    tiny = answered(cast, String(data='segments: [{depth: 1.0, move_time: 1.0e-300}]'),
                    'cast_plan')
    assert not tiny['accepted']
    bomb = answered(cast, String(data=alias_bomb()), 'cast_plan')
    assert not bomb['accepted'] and len(bomb['reason']) < 1000
    assert not answered(cast, String(data=huge_plan()), 'cast_plan')['accepted']
    for text in ('{"latched": "yes"}', '[' * 5000, '{"state": 1, "latched": true}', 'x' * 5000):
        safety.publish(String(data=text))
    for bad in (math.nan, math.inf, -1e300):
        depth.publish(Float64(data=bad))
    assert answered(command, Float64(data=2.0), 'depth_command')['accepted']

    # The sensor: readings with impossible variance or header are refused, good ones taken.
    def reading(value, variance=0.0, nanosec=0, frame='payload'):
        message = FluidPressure(fluid_pressure=value, variance=variance)
        message.header.stamp.nanosec = nanosec
        message.header.frame_id = frame
        return message

    good = reading(SURFACE + 1.0 * RHO_G)
    assert probe.spin_until(lambda: pressure.publish(good) or probe.spin_for(0.05) or depths,
                            10.0)
    probe.spin_for(0.2)
    seen = len(depths)
    for bad in (reading(SURFACE + 1.01 * RHO_G, variance=math.nan),
                reading(SURFACE + 1.01 * RHO_G, variance=-1.0),
                reading(SURFACE + 1.01 * RHO_G, variance=math.inf),
                reading(SURFACE + 1.01 * RHO_G, nanosec=4_000_000_000),
                reading(SURFACE + 1.01 * RHO_G, frame='f' * 1000),
                reading(1e300), reading(-5.0), reading(SURFACE + 1.02 * RHO_G)):
        pressure.publish(bad)
        probe.spin_for(0.05)
    assert probe.spin_until(lambda: len(depths) > seen, 5.0)
    probe.spin_for(0.3)
    assert [round(v, 3) for _, v in depths[seen:]] == [1.02]
    log = stack.log('depth_sensor')
    assert 'variance' in log and 'malformed header' in log

    codes = stack.stop()  # SIGINT: both still answer it, cleanly
    assert codes == {'trajectory_publisher': 0, 'depth_sensor': 0}


def test_releasing_an_operator_stop_mid_move_continues_from_where_the_payload_is(
        stacks, start_stack, tmp_path):
    stack, probe = start_stack('/pause_test', params=[BENCH])
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    setpoints = probe.record(Float64, 'depth_setpoint', COMMAND_QOS)
    states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, lambda m: json.loads(m.data))
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    stop = probe.publisher(Bool, 'winch/stop', COMMAND_QOS)
    assert probe.wait_for_subscriber(command) and probe.wait_for_subscriber(stop)
    assert probe.spin_until(lambda: true_depth, 10.0)
    assert probe.command(command, Float64(data=4.0))['accepted']
    assert probe.spin_until(lambda: last(setpoints, 0.0) > 2.0, 15.0)  # past the peak speed
    stop.publish(Bool(data=True))
    assert probe.spin_until(lambda: last(states, {}).get('state') == PAUSED, 5.0)
    assert probe.spin_until(lambda: last(safety, {}).get('latched'), 5.0)
    latched = len(rates)
    probe.spin_for(3.0)  # the operator holds the stop for a while
    held = last(states)
    released = len(rates)
    released_safety = len(safety)
    stop.publish(Bool(data=False))
    assert probe.spin_until(lambda: last(states, {}).get('plan', 0) > held['plan']
                            and last(states)['state'] == DONE, 30.0)
    resumed = last(states)
    assert resumed['source'] == 'depth_command 4 m (resumed)' and resumed['target_depth'] == 4.0
    assert probe.spin_until(lambda: abs(last(true_depth) - 4.0) < 0.03, 10.0)
    probe.spin_for(1.0)
    # While stopped the payload stayed; after release: no lurch, no overshoot, no re-latch.
    assert {v for _, v in rates[latched + 1:released]} == {0.0}
    after = [v for _, v in rates[released:]]
    # The plan's moves use at most 0.8 of the bench's 1500 Hz; the controller adds a little,
    # and trims a few mm at arrival (tens of Hz back; the lurch was -1337 Hz).
    normal_peak = 0.8 * 1500.0
    assert max(after) <= normal_peak * 1.1 and min(after) > -0.15 * normal_peak
    assert max(v for _, v in true_depth) < 4.0 + 0.05
    assert not any(s['latched'] for s in safety[released_safety + 1:])


def test_a_command_taken_during_a_latched_hold_starts_on_release_from_the_measured_depth(
        stacks, start_stack, tmp_path):
    stack, probe = start_stack('/defer_test', nodes=('trajectory_publisher',))
    results = probe.record(String, 'command_result', COMMAND_QUEUE_QOS,
                           lambda m: json.loads(m.data))
    setpoints = probe.record(Float64, 'depth_setpoint', COMMAND_QOS)
    states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    safety = probe.publisher(String, 'winch/safety', LATCHED_QOS)
    assert probe.wait_for_subscriber(command) and probe.wait_for_subscriber(safety)
    safety.publish(String(data='{"state": "operator stop", "latched": true}'))
    assert probe.spin_until(lambda: 'paused' in stack.log('trajectory_publisher'), 10.0)
    command.publish(Float64(data=1.0))
    assert probe.spin_until(lambda: answers_to(results, 'depth_command'), 10.0)
    deferred = answers_to(results, 'depth_command')[-1]
    assert deferred['accepted'] and deferred['deferred']
    assert not setpoints

    # Released before any depth was heard: nowhere to start from, said, and nothing runs.
    safety.publish(String(data='{"state": "ok", "latched": false}'))
    assert probe.spin_until(lambda: 'plan cannot continue' in stack.log('trajectory_publisher'),
                            10.0)
    assert last(states)['state'] == 'waiting' and not setpoints
    # Latched again with the depth heard: the next command starts on release, from there.
    safety.publish(String(data='{"state": "stall or slack", "latched": true}'))
    for _ in range(20):
        depth.publish(Float64(data=0.3))
        probe.spin_for(0.05)
    command.publish(Float64(data=1.0))
    assert probe.spin_until(lambda: len(answers_to(results, 'depth_command')) == 2, 10.0)
    safety.publish(String(data='{"state": "ok", "latched": false}'))
    assert probe.spin_until(lambda: last(states, {}).get('state') == MOVING, 10.0)
    assert last(states)['source'] == 'depth_command 1 m'
    assert probe.spin_until(lambda: setpoints, 5.0)
    assert setpoints[0][1] == pytest.approx(0.3, abs=0.01)  # one tick into the move


def test_a_hold_until_settled_ends_early_and_every_hold_is_reported(start_stack, tmp_path):
    stack, probe = start_stack('/settle_test', nodes=('trajectory_publisher',))
    from tether_mpc.core.holds import parse_hold_event
    from tether_mpc.nodes.qos import RESULT_QOS
    events = probe.record(String, 'hold_event', RESULT_QOS, lambda m: parse_hold_event(m.data))
    states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
    setpoints = probe.record(Float64, 'depth_setpoint', COMMAND_QOS)
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    cast = probe.publisher(String, 'cast_plan', COMMAND_QUEUE_QOS)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QUEUE_QOS)
    # A winch that follows the setpoint exactly: the depth settles at once in every hold.
    probe.node.create_timer(0.02, lambda: depth.publish(Float64(data=last(setpoints, 0.0))))
    assert probe.wait_for_subscriber(cast) and probe.wait_for_subscriber(command)
    settling = String(data='segments: [{depth: 0.5, move_time: 1.0, hold_time: 30.0, '
                      'settle: {tolerance: 0.02, time: 1.0}}, '
                      '{depth: 0.3, move_time: 1.0, hold_time: 1.0}]')
    assert probe.command(cast, settling)['accepted']
    assert probe.spin_until(lambda: last(states, {}).get('state') == DONE, 15.0), (
        stack.log('trajectory_publisher')[-2000:])
    settled_state = next(s for _, s in states if s.get('settled'))
    assert settled_state['state'] == 'holding' and settled_state['segment'] == 1
    assert settled_state['hold_end'] - settled_state['hold_start'] < 2.0  # not the 30 s
    assert probe.spin_until(lambda: len(events) >= 3, 5.0)
    settled, first, second = [e for _, e in events[:3]]
    assert (settled['event'], first['ended'], second['ended']) == ('settled', 'settled', 'time')
    # UTC by the wall clock at each publishing: the same instant to within a millisecond.
    assert first['settle'] and first['settled'] == pytest.approx(settled['settled'], abs=1e-3)
    assert 1.0 <= first['settled'] - first['start'] < 1.6  # 1 s of readings, then at once
    # (The readings echo the setpoints heard: the first of the hold may lag its arrival.)
    assert first['samples'] > 20 and first['mean_depth'] == pytest.approx(0.5, abs=2e-3)
    assert second['end'] - second['start'] == pytest.approx(1.0)
    assert {e['plan'] for _, e in events} == {first['plan']}
    # The re-timed plan went on smoothly from the hold: no jump in the setpoints.
    values = [v for _, v in setpoints]
    assert max(abs(b - a) for a, b in zip(values, values[1:])) < 0.05
    # A hold cut by a new command is reported interrupted.
    cast.publish(String(data='segments: [{depth: 0.6, move_time: 0.5, hold_time: 30.0}]'))
    assert probe.spin_until(lambda: last(states, {}).get('state') == 'holding'
                            and last(states)['target_depth'] == 0.6, 10.0)
    probe.spin_for(0.5)
    command.publish(Float64(data=0.2))
    assert probe.spin_until(lambda: len(events) >= 4, 5.0)
    cut = events[3][1]
    assert (cut['ended'], cut['settle'], cut['settled']) == ('interrupted', False, None)
    assert cut['samples'] > 5 and cut['end'] - cut['start'] < 5.0
