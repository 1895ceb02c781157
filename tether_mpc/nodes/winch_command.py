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
``winch_command``: send one command to a running stack, from a shell, and confirm it.

Usage::

    winch_command --depth 3.5          # move to 3.5 m and hold there
    winch_command --cast CAST.yaml     # run a cast plan now
    winch_command --tare               # take the current pressure as the surface
    winch_command --stop               # operator stop (latched)
    winch_command --release            # release the latched holds
    winch_command --mission M.yaml     # run a mission (the mission node's schedule)
    winch_command --stop-mission       # end the running mission after its current cast
    winch_command --mission-state      # print the mission's state (latched JSON); sends nothing
    ... [--wait] [--timeout S] [--ros-args -r __ns:=/buoy3]

Waits (at most ``--timeout``) for the node that takes the command to listen, sends, and waits
(at most ``--timeout`` again) for that node's answer on ``command_result``. With ``--wait`` it
then prints the cast state until the new plan is done. Exit status 0 when the command was
taken (and, with ``--wait``, its plan done); 1 when nobody listened, it was refused, no answer
came, or the stack went away while waiting; 2 for bad arguments.
"""

import argparse
import json
import math
import sys

import rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Bool
from std_msgs.msg import Empty
from std_msgs.msg import Float64
from std_msgs.msg import String

from .clock import now_seconds
from .process import run_tool
from .qos import COMMAND_QOS
from .qos import LATCHED_QOS
from .qos import RESULT_QOS
from .trajectory_publisher import plan_digest
from ..core.cast_state import parse_cast_state
from ..core.mission import MissionError
from ..core.trajectory import CastPlanError
from ..core.trajectory import DONE
from ..io.missions import load_mission
from ..io.missions import mission_text

# Which node takes (and answers) each command.
TAKER = {'depth_command': 'trajectory_publisher', 'cast_plan': 'trajectory_publisher',
         'tare': 'depth_sensor', 'winch/stop': 'stepper_pfm', 'mission': 'mission',
         'mission_stop': 'mission'}
PLANNER = 'trajectory_publisher'


def _parser():
    parser = argparse.ArgumentParser(
        prog='winch_command',
        description='Send a depth command, a cast plan, a tare, an operator stop or a mission, '
        'and wait for the node that takes it to confirm it.')
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument('--depth', type=float, help='target depth, m (positive down)')
    what.add_argument('--cast', help='cast plan YAML file')
    what.add_argument('--tare', action='store_true', help='tare the depth sensor')
    what.add_argument('--stop', action='store_true', help='operator stop: winch/stop true')
    what.add_argument('--release', action='store_true',
                      help='release the latched holds: winch/stop false')
    what.add_argument('--mission', help='mission YAML file (its cast files are inlined)')
    what.add_argument('--stop-mission', action='store_true',
                      help='end the running mission after its current cast')
    what.add_argument('--mission-state', action='store_true',
                      help="print the mission node's mission_state (JSON) and exit; sends "
                      'nothing')
    parser.add_argument('--wait', action='store_true', help='wait until the new plan is done')
    parser.add_argument('--timeout', type=float, default=10.0,
                        help='seconds to wait for the stack to listen, and again for its '
                        'answer (default 10)')
    return parser


def _message(options):
    """Return ``(topic, message, match)``: ``match(answer)`` tells our own answer."""
    if options.tare:
        return 'tare', Empty(), lambda answer: True
    if options.stop_mission:
        return 'mission_stop', Empty(), lambda answer: True
    if options.mission:
        text = mission_text(load_mission(options.mission))
        digest = plan_digest(text)
        return 'mission', String(data=text), lambda answer: answer.get('mission_hash') == digest
    if options.stop or options.release:
        value = bool(options.stop)
        return 'winch/stop', Bool(data=value), lambda answer: answer.get('value', value) == value
    if options.cast:
        try:
            with open(options.cast, encoding='utf-8') as stream:
                text = stream.read()
        except (OSError, UnicodeDecodeError) as error:
            why = error.strerror if isinstance(error, OSError) else 'not UTF-8 text'
            raise CastPlanError(f'cannot read cast plan {options.cast}: {why}') from None
        digest = plan_digest(text)
        return 'cast_plan', String(data=text), lambda answer: answer.get('plan_hash') == digest
    depth = options.depth
    return 'depth_command', Float64(data=depth), lambda answer: _same(answer.get('value'), depth)


def _same(value, sent):
    try:
        value = float(value)
    except (TypeError, ValueError):
        return False
    return value == sent or (math.isnan(value) and math.isnan(sent))


def main(args=None):
    """Entry point of ``ros2 run tether_mpc winch_command``."""
    argv = sys.argv if args is None else args
    options = _parser().parse_args(remove_ros_args(argv)[1:])
    if not (math.isfinite(options.timeout) and options.timeout > 0.0):
        print('error: --timeout must be a positive number of seconds', file=sys.stderr)
        return 2
    if options.mission_state:
        return run_tool(lambda: Node('winch_command'), lambda node: _show(node, options), argv)
    try:
        topic, message, match = _message(options)
    except (CastPlanError, MissionError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    return run_tool(lambda: Node('winch_command'),
                    lambda node: _send(node, topic, message, match, options), argv)


def _spin_until(node, condition, timeout):
    deadline = now_seconds(node) + timeout
    while not condition() and now_seconds(node) < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return condition()


def _has(node, endpoints, name):
    """Tell whether ``name`` (a node of our namespace) is among ``endpoints``."""
    return any(info.node_name == name and info.node_namespace == node.get_namespace()
               for info in endpoints)


def _send(node, topic, message, match, options):
    taker = TAKER[topic]
    answers = []
    states = []
    node.create_subscription(String, 'command_result', lambda m: answers.append(m.data),
                             RESULT_QOS)
    node.create_subscription(String, 'cast_state', lambda m: states.append(m.data), LATCHED_QOS)
    publisher = node.create_publisher(type(message), topic, COMMAND_QOS)
    name = node.resolve_topic_name(topic)
    results = node.resolve_topic_name('command_result')
    # The taker itself must hear the command and we its answer: a recorder listening is not
    # enough (ros2 topic pub --once sends as soon as anybody listens).
    if not _spin_until(node, lambda: _has(node, node.get_subscriptions_info_by_topic(name), taker)
                       and _has(node, node.get_publishers_info_by_topic(results), taker),
                       options.timeout):
        print(f'error: {taker} does not listen on {name} (is the stack running, in this '
              'namespace and ROS_DOMAIN_ID?)', file=sys.stderr)
        return 1
    before = _plan_number(states)
    publisher.publish(message)
    print(f'sent to {name}', flush=True)
    mine = []

    def answered():
        while answers:
            try:
                answer = json.loads(answers.pop(0))
            except ValueError:
                continue
            if (isinstance(answer, dict) and answer.get('node') == taker
                    and answer.get('command') == topic and match(answer)):
                mine.append(answer)
        return bool(mine)

    if not _spin_until(node, answered, options.timeout):
        print(f'error: no answer from {taker} in {options.timeout:g} s: the command may not '
              'have been taken', file=sys.stderr)
        return 1
    answer = mine[0]
    print(json.dumps(answer, sort_keys=True), flush=True)
    if not answer.get('accepted'):
        print(f'error: {taker} refused {topic}: {answer.get("reason", "")}', file=sys.stderr)
        return 1
    if options.wait and topic in ('depth_command', 'cast_plan'):
        return _follow(node, states, answer.get('plan'), before)
    return 0


def _show(node, options):
    """Print the latched mission_state once it comes; 1 if none in ``--timeout``."""
    states = []
    node.create_subscription(String, 'mission_state', lambda m: states.append(m.data),
                             LATCHED_QOS)
    if not _spin_until(node, lambda: states, options.timeout):
        print(f'error: no {node.resolve_topic_name("mission_state")} in {options.timeout:g} s '
              '(is the mission node running, in this namespace and ROS_DOMAIN_ID?)',
              file=sys.stderr)
        return 1
    print(states[-1], flush=True)
    return 0


def _plan_number(states):
    state = _latest(states)
    return state['plan'] if state else 0


def _latest(states):
    """Return the newest well-formed cast state received, or None."""
    for text in reversed(states):
        try:
            return parse_cast_state(text)
        except ValueError:
            continue
    return None


def _follow(node, states, plan, before):
    """Print the cast state until ``plan`` is done; return the status."""
    cast_state = node.resolve_topic_name('cast_state')
    shown = None
    resumed = None  # what the planner calls our plan when it continues it after a safety hold
    while True:
        state = _latest(states)
        if state is not None and plan is None and state['plan'] > before:
            plan = state['plan']  # taken during a safety hold: it started on release
        if state is not None and plan is not None and state['plan'] == plan:
            resumed = state['source'].removesuffix(' (resumed)') + ' (resumed)'
        elif (state is not None and plan is not None and state['plan'] > plan
              and state['source'] == resumed):
            plan = state['plan']
        if state is not None and plan is not None and state['plan'] == plan:
            key = (state['state'], state['segment'])
            if key != shown:
                print(f'{state["state"]} segment {state["segment"]}/{state["segments"]}',
                      flush=True)
                shown = key
            if state['state'] == DONE:
                return 0
        if state is not None and plan is not None and state['plan'] > plan:
            print(f'error: plan {plan} was replaced by plan {state["plan"]} '
                  f'({state["source"]}) before it was done', file=sys.stderr)
            return 1
        if not _has(node, node.get_publishers_info_by_topic(cast_state), PLANNER):
            print(f'error: {PLANNER} went away (nobody publishes {cast_state}) before the plan '
                  'was done', file=sys.stderr)
            return 1
        rclpy.spin_once(node, timeout_sec=0.1)
