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
The motor's side of hostile input, over real DDS: ``stepper_pfm`` and ``dmc_controller``.

Bad messages are refused and the nodes stay up; a wrong depth cannot take the payload past the
cable-out limit; a release resumes without a lurch; a second publisher of what the winch obeys
holds it. These start node processes; they are marked ``ros``.
"""

import array
import json
import math

from geometry_msgs.msg import Twist
import pytest
from std_msgs.msg import Bool
from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import MultiArrayDimension
from std_msgs.msg import String
from tether_mpc.core.safety import CABLE
from tether_mpc.core.safety import OPERATOR
from tether_mpc.core.safety import OVERRUN
from tether_mpc.nodes.preview import preview_message
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import RESULT_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import last

pytestmark = pytest.mark.ros

RHO_G = 1029.0 * 9.80665   # Pa/m, the shipped fluid_density and gravity
DEPTH_PER_PULSE = 0.5e-3   # m, the shipped depth_per_pulse
MAX_ACCEL = 6000.0         # Hz/s, the shipped max_pulse_accel
PERIOD = 0.05              # s, the shipped control_period
PUBLISHER = {'depth': 'depth_sensor', 'winch/cmd_vel': 'dmc_controller'}


def _running(stack, name):
    return stack.processes[name].poll() is None


def _json(message):
    return json.loads(message.data)


def test_hostile_messages_to_the_stepper_are_refused_and_its_stop_latch_holds(
        stacks, start_stack, tmp_path):
    """The probe is the controller: it alone sends winch/cmd_vel."""
    stack, probe = start_stack(
        '/hostile_stepper', nodes=('sim_plant', 'depth_sensor', 'stepper_pfm'),
        sets=['sim_plant.initial_depth=3.0', 'stepper_pfm.initial_cable_out=3.0'])
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, _json)
    cmd_vel = probe.publisher(Twist, 'winch/cmd_vel', COMMAND_QOS)
    state = probe.publisher(String, 'cast_state', LATCHED_QOS)
    stop = probe.publisher(Bool, 'winch/stop', COMMAND_QOS)
    assert probe.wait_for_subscriber(cmd_vel) and probe.wait_for_subscriber(stop)
    assert probe.wait_for_subscriber(state)

    def command(speed, **angular):
        message = Twist()
        message.linear.z = speed
        for axis, value in angular.items():
            setattr(message.angular, axis, value)
        cmd_vel.publish(message)
        probe.spin_for(0.05)

    assert probe.spin_until(lambda: command(-0.25) or last(rates, 0.0) > 400.0, 10.0)
    # A NaN anywhere in the command is a command to stop, not only in linear.z.
    assert probe.spin_until(lambda: command(-0.25, x=math.nan) or last(rates) == 0.0, 2.0)
    for _ in range(10):
        command(-0.25, z=math.inf)
    assert {v for _, v in rates[-5:]} == {0.0}
    assert last(safety)['state'] == 'ok'  # refused by the command check, not held
    stop.publish(Bool(data=True))
    # Depth no sensor could read, on the stepper's own depth topic (a second publisher of
    # depth: held for that too from now on).
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    assert probe.wait_for_subscriber(depth)

    def bad_depths_refused():
        # Best effort: sent before the stepper's side of the match, a reading is lost.
        for value in (math.nan, 1e300, -1e300):
            depth.publish(Float64(data=value))
        probe.spin_for(0.1)
        return 'depth refused' in stack.log('stepper_pfm')
    assert probe.spin_until(bad_depths_refused, 10.0)
    assert probe.spin_until(lambda: last(safety, {}).get('state') == OPERATOR, 5.0)
    for text in ('{"state": "moving"}', 'not json', '[1, 2]', '{"state": "holding", '
                 '"target_depth": "deep", "hold_start": null}', '[' * 5000 + ']' * 5000):
        state.publish(String(data=text))
        probe.spin_for(0.1)
    for _ in range(10):
        command(-0.25)
    assert _running(stack, 'stepper_pfm')
    assert last(safety)['state'] == OPERATOR and last(safety)['latched']
    assert {v for _, v in rates[-5:]} == {0.0}
    log = stack.log('stepper_pfm')
    assert 'cast_state refused' in log and 'depth refused' in log
    assert 'winch/cmd_vel' in log and 'refused (not all finite)' in log


def _controller_preview(values, spacing=0.05):
    return preview_message(values, spacing)


def test_hostile_messages_to_the_controller_are_refused_and_it_commands_nothing_wild(
        stacks, start_stack, tmp_path):
    """The probe is the sensor and the planner: it alone sends depth and the preview."""
    stack, probe = start_stack('/hostile_controller',
                               nodes=('dmc_controller',))
    speeds = probe.record(Twist, 'winch/cmd_vel', COMMAND_QOS, lambda m: m.linear.z)
    status = probe.record(String, 'controller_status', LATCHED_QOS, lambda m: _json(m)['state'])
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    preview = probe.publisher(Float64MultiArray, 'depth_setpoint_preview', COMMAND_QOS)
    assert probe.wait_for_subscriber(depth) and probe.wait_for_subscriber(preview)
    assert probe.spin_until(lambda: status, 10.0)

    def feed(values, depth_value=5.0, seconds=0.5, layout=None):
        message = _controller_preview(values)
        if layout is not None:
            message.layout.dim = layout
        end = probe.node.get_clock().now().nanoseconds + seconds * 1e9
        while probe.node.get_clock().now().nanoseconds < end:
            preview.publish(message)
            depth.publish(Float64(data=depth_value))
            probe.spin_for(0.05)

    hold = [5.0] * 201
    assert probe.spin_until(lambda: feed(hold, seconds=0.1) or last(status) == 'running', 10.0)
    seen = len(speeds)
    feed([5.0, math.nan] * 100)
    feed([1e300] * 201)
    feed([-1e300] * 201)
    feed(array.array('d', [5.0]) * 700001, seconds=0.2)
    feed(hold, layout=[MultiArrayDimension(label='depth_setpoint_m every inf s', size=201,
                                           stride=201)])
    feed(hold, layout=[])
    feed(hold, depth_value=math.nan)
    feed(hold, depth_value=1e300)
    feed(hold, depth_value=-1e300)
    feed(hold)
    assert _running(stack, 'dmc_controller')
    commanded = [v for _, v in speeds[seen:]]
    assert commanded and all(math.isfinite(v) for v in commanded)
    # Holding at 5 m on a 5 m plan: nothing of what came in asks for more than a creep.
    assert max(abs(v) for v in commanded) < 0.02
    assert last(status) == 'running'
    log = stack.log('dmc_controller')
    assert 'setpoint preview refused: preview setpoints must be finite' in log
    assert 'more like it not shown' in log and 'depth refused' in log

    safety = probe.publisher(String, 'winch/safety', LATCHED_QOS)
    assert probe.wait_for_subscriber(safety)
    for text in ('{"state": 1, "stopped": true}', 'null', '{"stopped": "yes"}', '[' * 5000):
        safety.publish(String(data=text))
    feed(hold)
    assert _running(stack, 'dmc_controller') and last(status) == 'running'
    assert 'winch/safety refused' in stack.log('dmc_controller')


def test_a_false_tare_cannot_take_the_payload_past_the_cable_out_limit(start_stack, tmp_path):
    """At 1.8 m the sensor is told this is the surface; then a command to the bottom."""
    max_depth = 5.0
    false_surface = 101325.0 + 1.8 * RHO_G
    stack, probe = start_stack(
        '/cable_test',
        sets=[f'/**.max_depth={max_depth}', 'sim_plant.initial_depth=1.8',
              'stepper_pfm.initial_cable_out=1.8',
              f'depth_sensor.surface_pressure={false_surface}'])
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    depths = probe.record(Float64, 'depth', SENSOR_QOS)
    cable = probe.record(Float64, 'winch/cable_out', SENSOR_QOS)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, _json)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    assert probe.wait_for_subscriber(command)
    assert probe.spin_until(lambda: true_depth and depths, 10.0)
    assert abs(last(depths)) < 0.05 and abs(last(true_depth) - 1.8) < 0.05
    assert probe.command(command, Float64(data=max_depth - 0.05))['accepted']
    # The old stepper let this run to 1.8 m past max_depth; the depth never said so.
    assert probe.spin_until(lambda: CABLE in last(safety, {}).get('holds', ())
                            or last(true_depth) > max_depth + 0.5, 30.0)
    probe.spin_for(2.0)  # the controller keeps asking to go deeper
    # Past the limit by what runs on between the stepper's updates and the plant's ticks (a
    # few 50 ms ticks at full speed), not by the 1.8 m the depth is wrong.
    step = 1500.0 * DEPTH_PER_PULSE * 0.05
    assert max(v for _, v in true_depth) < max_depth + 4 * step
    assert max(v for _, v in cable) < max_depth + step
    assert CABLE in last(safety)['holds'] and last(safety)['state'] == CABLE
    assert last(depths) < max_depth - 1.5  # the depth reads 1.8 m short all the while
    assert 'safety: motor held: at the cable-out limit' in stack.log('stepper_pfm')


def test_a_release_resumes_from_rest_without_a_lurch_and_says_what_it_released(
        stacks, start_stack, tmp_path):
    """Stopped at a hold; while stopped a current lifts the payload 0.3 m off the setpoint."""
    target, lift = 2.0, 0.3
    stack, probe = start_stack(
        '/release_test',
        sets=['stepper_pfm.overrun_time=1.0', 'sim_plant.displacement_times=[9.0]',
              f'sim_plant.displacement_offsets=[{lift}]',
              'sim_plant.displacement_durations=[600.0]'])
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    speeds = probe.record(Twist, 'winch/cmd_vel', COMMAND_QOS, lambda m: m.linear.z)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, _json)
    results = probe.record(String, 'command_result', RESULT_QOS, _json)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    stop = probe.publisher(Bool, 'winch/stop', COMMAND_QOS)
    assert probe.wait_for_subscriber(command) and probe.wait_for_subscriber(stop)
    assert probe.spin_until(lambda: true_depth, 10.0)
    probe.spin_for(0.5)
    command.publish(Float64(data=target))
    assert probe.spin_until(lambda: abs(last(true_depth, 0.0) - target) < 0.02, 30.0)
    stop.publish(Bool(data=True))
    assert probe.spin_until(lambda: last(safety, {}).get('state') == OPERATOR, 2.0)
    # The lift comes while stopped (9 s after the plan started); the stop then lasts 3 s more,
    # with the controller looking at 0.3 m of error all the while.
    assert probe.spin_until(lambda: last(true_depth) < target - lift + 0.01, 20.0)
    probe.spin_for(3.0)
    stopped_at = last(true_depth)
    released_at = len(speeds)
    safety_at = len(safety)
    stop.publish(Bool(data=False))
    assert probe.spin_until(lambda: abs(last(true_depth) - target) < 0.02
                            or any(s['latched'] for _, s in safety[safety_at:]), 30.0)
    probe.spin_for(2.0)
    # No latch came back: not the old plan's overrun, nor anything else.
    assert not [s for _, s in safety if s.get('state') == OVERRUN]
    assert not last(safety)['latched']
    # From rest: the first commands after the release climb at the motor's acceleration.
    after = [0.0] + [v / DEPTH_PER_PULSE for _, v in speeds[released_at:]]
    steps = [abs(b - a) for a, b in zip(after, after[1:])]
    assert max(steps[:10]) <= MAX_ACCEL * PERIOD * 1.05
    # And it arrives without overshooting, from wherever the stop left it.
    assert stopped_at < target - lift + 0.01
    assert max(v for _, v in true_depth) < target + 0.015
    # It said what it released, on winch/safety and in its answer to the command.
    assert [s['released'] for _, s in safety[safety_at:] if 'released' in s] == [[OPERATOR]]
    answer = [r for _, r in results if r['command'] == 'winch/stop'][-1]
    assert answer['accepted'] and answer['released'] == [OPERATOR]
    assert answer['reason'] == 'released: operator stop; still holding: nothing'
    assert 'winch/stop false: released: operator stop' in stack.log('stepper_pfm')


def test_a_second_publisher_of_what_the_winch_obeys_holds_it_and_is_named(start_stack, tmp_path,
                                                                          one_process):
    stack, probe = start_stack('/intruder_test', one_process=one_process)
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, _json)
    status = probe.record(String, 'controller_status', LATCHED_QOS, lambda m: _json(m)['state'])
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    assert probe.wait_for_subscriber(command)
    assert probe.spin_until(lambda: true_depth and status, 10.0)
    probe.spin_for(0.5)
    command.publish(Float64(data=2.0))
    assert probe.spin_until(lambda: abs(last(true_depth, 0.0) - 2.0) < 0.02, 30.0)
    assert probe.spin_until(lambda: last(safety, {}).get('state') == 'ok', 5.0)

    stop = probe.publisher(Bool, 'winch/stop', COMMAND_QOS)
    assert probe.wait_for_subscriber(stop)
    for topic, message_type, qos, message in (
            ('depth', Float64, SENSOR_QOS, Float64(data=0.5)),
            ('winch/cmd_vel', Twist, COMMAND_QOS, Twist())):
        if message_type is Twist:
            message.linear.z = -0.5  # down at 1000 Hz
        name = f'/intruder_test/{topic}'
        intruder = probe.publisher(message_type, topic, qos)
        assert probe.wait_for_subscriber(intruder)

        def contested():
            return any(hold.startswith(f'more than one publisher of {name}')
                       for hold in last(safety).get('holds', ()))

        def attack():
            intruder.publish(message)
            probe.spin_for(0.05)
            return contested() and last(rates) == 0.0
        # The old stack followed the intruder at full speed until a latch stopped it.
        assert probe.spin_until(attack, 5.0)
        held_at = last(true_depth)
        held = len(rates)
        for _ in range(30):
            attack()
        assert {v for _, v in rates[held:]} == {0.0}
        assert abs(last(true_depth) - held_at) < 0.01
        reason = next(h for h in last(safety)['holds'] if h.startswith('more than one'))
        assert reason.endswith(f'{name} (/intruder_test/{PUBLISHER[topic]}, '
                               '/intruder_test/probe)')
        assert last(safety)['stopped']
        probe.node.destroy_publisher(intruder)
        assert probe.spin_until(lambda: not contested(), 10.0)
        # What the intruder's messages did before it was seen (a stall judged on its depths)
        # stays latched until the operator releases it.
        stop.publish(Bool(data=False))
        assert probe.spin_until(lambda: last(safety)['state'] == 'ok', 5.0)
    assert 'inputs contested' in [s for _, s in status]
    # Free again: it goes back to where it was told.
    assert probe.spin_until(lambda: abs(last(true_depth) - 2.0) < 0.02, 20.0)
    log = stack.log('stepper_pfm')
    assert 'more than one publisher of /intruder_test/depth' in log
    assert 'more than one publisher of /intruder_test/winch/cmd_vel' in log
    assert 'more than one publisher of /intruder_test/depth' in stack.log('dmc_controller')
