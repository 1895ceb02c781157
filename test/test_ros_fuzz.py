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
Hostile messages on every topic every node of a running stack listens to.

The topics come from the node graph, not from a list here, so a node that gains a subscription
is fuzzed too. Each gets payloads of its own type that a careless or hostile local publisher
could send (non-finite and absurd numbers, malformed JSON and YAML, huge and nested texts, bad
array layouts); afterwards every node must still run, the winch must have stayed inside its
envelope and limits, and the stack must still obey a plain depth command.
"""

import math

from geometry_msgs.msg import Twist
import pytest
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Bool
from std_msgs.msg import Empty
from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import MultiArrayDimension
from std_msgs.msg import String

from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.nodes.topics import STACK_TOPICS
from tether_mpc.stack import last
from tether_mpc.stack import NODES
from tether_mpc.stack import Probe
from tether_mpc.stack import Stack

pytestmark = pytest.mark.ros

NAMESPACE = '/fuzz'
MAX_DEPTH = 10.0  # the shipped envelope
NUMBERS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320, -0.0, 4e9, -4e9)
ALIAS_BOMB = 'a: &a ["x","x","x","x","x","x","x","x","x"]\n' + ''.join(
    f'{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},'
    f'*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},'
    f'*{chr(97 + i)}]\n' for i in range(8))
TEXTS = ('', 'null', '[]', '{', '{"state": "moving"}', '{"state": "holding", "target_depth": '
         '"deep", "hold_start": null}', '{"state": "ok", "latched": "yes"}',
         '{"state": 1e999}', '[' * 100000, 'x' * 1_000_000, ALIAS_BOMB,
         'segments: [{depth: 1e-320}, {depth: 0, move_time: 1e-300}]',
         'segments: [{depth: 5.0, move_time: 1e308}]', 'segments: [{depth: -0.0}]')


def _floats():
    return [Float64(data=value) for value in NUMBERS]


def _twists():
    messages = []
    for value in NUMBERS:
        message = Twist()
        message.linear.z = value
        message.angular.x = value
        messages.append(message)
    return messages


def _pressures():
    messages = []
    for value in NUMBERS + (0.0, -101325.0):
        message = FluidPressure()
        message.fluid_pressure = value
        message.variance = value
        message.header.frame_id = 'x' * 10000
        messages.append(message)
    return messages


def _arrays():
    messages = []
    layouts = ([], [MultiArrayDimension(label='depth_setpoint_m every 0.05 s', size=3,
                                        stride=3)],
               [MultiArrayDimension(label='depth_setpoint_m every nan s', size=3, stride=3)],
               [MultiArrayDimension(label='depth_setpoint_m every -1 s', size=3, stride=3)],
               [MultiArrayDimension(label='x' * 10000, size=1, stride=1)] * 2)
    for layout in layouts:
        for data in ([], [math.nan] * 3, [1e300] * 3, [-5.0] * 3, [0.5] * 200000):
            message = Float64MultiArray()
            message.layout.dim = list(layout)
            message.data = data
            messages.append(message)
    return messages


PAYLOADS = {
    'std_msgs/msg/Float64': (Float64, _floats),
    'std_msgs/msg/String': (String, lambda: [String(data=text) for text in TEXTS]),
    'geometry_msgs/msg/Twist': (Twist, _twists),
    'sensor_msgs/msg/FluidPressure': (FluidPressure, _pressures),
    'std_msgs/msg/Float64MultiArray': (Float64MultiArray, _arrays),
    'std_msgs/msg/Empty': (Empty, lambda: [Empty()] * 20),
    # winch/stop true is an order every node must take; a flood of releases must not move it.
    'std_msgs/msg/Bool': (Bool, lambda: [Bool(data=False)] * 20),
}


def _subscribed_topics(probe):
    topics = {}
    for name in NODES:
        for topic, types in probe.node.get_subscriber_names_and_types_by_node(name, NAMESPACE):
            if topic.startswith(NAMESPACE + '/'):
                topics[topic] = types[0]
    return topics


def _qos(topic):
    relative = topic[len(NAMESPACE) + 1:]
    return STACK_TOPICS.get(relative, (None, COMMAND_QOS))[1]


@pytest.fixture
def fuzzed(tmp_path, one_process):
    stack = Stack(tmp_path / 'fuzz', NAMESPACE, sets=['sim_plant.noise_std=0.0'],
                  one_process=one_process)
    probe = Probe(NAMESPACE, name='fuzzer')
    yield stack, probe
    probe.close()
    stack.stop()


def test_every_node_survives_hostile_messages_on_every_topic_it_reads(fuzzed):
    stack, probe = fuzzed
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    probe.record(String, 'winch/safety', LATCHED_QOS)
    # Every node's subscriptions in the graph (they are made at start).
    assert probe.spin_until(lambda: all(
        probe.node.get_subscriber_names_and_types_by_node(n, NAMESPACE) for n in NODES)
        if all((n, NAMESPACE) in probe.node.get_node_names_and_namespaces() for n in NODES)
        else False, 30.0)
    probe.spin_for(1.0)
    topics = _subscribed_topics(probe)
    assert {'/fuzz/winch/cmd_vel', '/fuzz/cast_state', '/fuzz/depth_setpoint_preview',
            '/fuzz/pressure', '/fuzz/cast_plan', '/fuzz/depth'} <= set(topics)
    unknown = {t: kind for t, kind in topics.items() if kind not in PAYLOADS}
    assert not unknown, f'no hostile payloads for {unknown}: add some'
    # Go somewhere first, so that hostile input meets a winch that is moving.
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    assert probe.wait_for_subscriber(command)
    assert probe.spin_until(lambda: true_depth, 20.0)
    assert probe.command(command, Float64(data=2.0))['accepted']
    assert probe.spin_until(lambda: last(true_depth, 0.0) > 0.5, 30.0)
    publishers = []
    for topic, kind in sorted(topics.items()):
        message_type, make = PAYLOADS[kind]
        publisher = probe.publisher(message_type, topic, _qos(topic))
        publishers.append(publisher)
        probe.wait_for_subscriber(publisher, timeout=5.0)
        for message in make():
            publisher.publish(message)
            probe.spin_for(0.005)
        probe.spin_for(0.2)
    probe.spin_for(2.0)
    dead = {name: process.poll() for name, process in stack.processes.items()
            if process.poll() is not None}
    assert not dead, f'nodes died: {dead}; see ' + ', '.join(
        stack.log(name)[-2000:] for name in dead)
    # The winch stayed inside its envelope and limits while all that came in.
    assert max(depth for _, depth in true_depth) <= MAX_DEPTH
    # (The probe hears its own hostile pulse rates, sent to sim_plant: those are not the
    # stepper's.)
    applied = [rate for _, rate in rates if not any(
        rate == value or (math.isnan(rate) and math.isnan(value)) for value in NUMBERS)]
    assert applied and max(abs(rate) for rate in applied) <= 1500.0
    # With the hostile publishers gone, the stack obeys a plain command again.
    for publisher in publishers:
        probe.node.destroy_publisher(publisher)
    release = probe.publisher(Bool, 'winch/stop', COMMAND_QOS)
    probe.wait_for_subscriber(release)
    probe.spin_for(2.0)  # the graph forgets the hostile publishers
    release.publish(Bool(data=False))  # whatever latched on the way
    probe.spin_for(1.0)
    command.publish(Float64(data=1.0))
    assert probe.spin_until(lambda: abs(last(true_depth) - 1.0) < 0.05, 60.0), (
        last(true_depth), stack.log('stepper_pfm')[-3000:])
