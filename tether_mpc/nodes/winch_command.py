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
``winch_command``: send one command to a running stack, from a shell.

Usage::

    winch_command --depth 3.5          # move to 3.5 m and hold there
    winch_command --cast CAST.yaml     # run a cast plan now
    winch_command --tare               # take the current pressure as the surface
    ... [--wait] [--timeout S] [--ros-args -r __ns:=/buoy3]

Waits for the stack to be listening, sends, and with ``--wait`` prints the cast state until the
new plan is done. Exit status 0 when sent (and done), 1 when nobody listened or it was refused,
2 for bad arguments.
"""

import argparse
import json
import sys

import rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Empty
from std_msgs.msg import Float64
from std_msgs.msg import String

from .common import COMMAND_QOS
from .common import LATCHED_QOS
from .common import now_seconds
from .common import run_tool
from ..core.trajectory import CastPlanError
from ..core.trajectory import DONE


def _parser():
    parser = argparse.ArgumentParser(prog='winch_command',
                                     description='Send a depth command, a cast plan or a tare.')
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument('--depth', type=float, help='target depth, m (positive down)')
    what.add_argument('--cast', help='cast plan YAML file')
    what.add_argument('--tare', action='store_true', help='tare the depth sensor')
    parser.add_argument('--wait', action='store_true', help='wait until the new plan is done')
    parser.add_argument('--timeout', type=float, default=10.0,
                        help='seconds to wait for the stack to listen (default 10)')
    return parser


def _message(options):
    if options.tare:
        return 'tare', Empty()
    if options.cast:
        try:
            with open(options.cast, encoding='utf-8') as stream:
                return 'cast_plan', String(data=stream.read())
        except OSError as error:
            raise CastPlanError(f'cannot read cast plan {options.cast}: {error.strerror}')
    return 'depth_command', Float64(data=options.depth)


def main(args=None):
    """Entry point of ``ros2 run tether_mpc winch_command``."""
    argv = sys.argv if args is None else args
    options = _parser().parse_args(remove_ros_args(argv)[1:])
    try:
        topic, message = _message(options)
    except CastPlanError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    return run_tool(lambda: Node('winch_command'),
                    lambda node: _send(node, topic, message, options), argv)


def _send(node, topic, message, options):
    states = []
    node.create_subscription(String, 'cast_state', lambda m: states.append(json.loads(m.data)),
                             LATCHED_QOS)
    publisher = node.create_publisher(type(message), topic, COMMAND_QOS)
    deadline = now_seconds(node) + options.timeout
    while publisher.get_subscription_count() == 0 and now_seconds(node) < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if publisher.get_subscription_count() == 0:
        print(f'error: nobody subscribes to {node.resolve_topic_name(topic)} (is the stack '
              'running, in this namespace and ROS_DOMAIN_ID?)', file=sys.stderr)
        return 1
    if topic != 'tare':
        # The latched cast state tells which plan runs now, so a refusal can be told apart.
        while not states and now_seconds(node) < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    before = states[-1].get('plan', 0) if states else 0
    publisher.publish(message)
    print(f'sent to {node.resolve_topic_name(topic)}', flush=True)
    return _follow(node, states, before, options) if topic != 'tare' else 0


def _follow(node, states, before, options):
    """Wait for the new plan to appear (and, with --wait, to be done); return the status."""
    deadline = now_seconds(node) + 2.0
    while now_seconds(node) < deadline and not (states and states[-1].get('plan', 0) > before):
        rclpy.spin_once(node, timeout_sec=0.05)
    if not (states and states[-1].get('plan', 0) > before):
        print('error: the command was refused (see the trajectory_publisher log)',
              file=sys.stderr)
        return 1
    shown = None
    while options.wait:
        state = states[-1]
        key = (state['state'], state['segment'])
        if key != shown:
            print(f'{state["state"]} segment {state["segment"]}/{state["segments"]}', flush=True)
            shown = key
        if state['state'] == DONE:
            break
        rclpy.spin_once(node, timeout_sec=0.1)
    return 0
