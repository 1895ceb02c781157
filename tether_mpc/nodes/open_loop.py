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
``open_loop``: drive the winch through a fixed pulse-rate profile, for identification.

Usage::

    open_loop [--profile "600:2 0:1 -600:2 0:1"] [--period 0.05] [--params P.yaml]
        [--ros-args -r __ns:=/buoy3]

After a second at rest, each ``RATE:SECONDS`` step is held for its time (pulse rate in Hz,
positive paying out); the tool publishes ``winch/cmd_vel`` every ``period`` (converted with
``depth_per_pulse``, which ``stepper_pfm`` converts back), then zero, and exits. Record it
(``recorder``) and fit it with ``python -m tether_mpc.tools.identify``.
"""

import argparse
import sys

from geometry_msgs.msg import Twist
import rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from .clock import now_seconds
from .process import run_tool
from .qos import COMMAND_QOS
from ..core.settings import SettingsError
from ..core.settings import WinchLimits
from ..core.stepper import pulse_rate_to_speed
from ..io.params import collect_parameters
from ..io.params import node_settings

DEFAULT_PROFILE = '600:2 0:1 -600:2 0:1 1200:1.5 0:1 -1200:1.5 0:1'


def parse_profile(text, limits):
    """Parse ``RATE:SECONDS`` steps; raise SettingsError for a malformed or too fast one."""
    steps = []
    for item in text.split():
        rate, sep, seconds = item.partition(':')
        try:
            rate, seconds = float(rate), float(seconds)
        except ValueError:
            raise SettingsError(f'profile step {item!r}: expected RATE_HZ:SECONDS') from None
        if not sep or not seconds > 0.0:
            raise SettingsError(f'profile step {item!r}: expected RATE_HZ:SECONDS, SECONDS > 0')
        if abs(rate) > limits.max_pulse_rate:
            raise SettingsError(f'profile step {item!r}: {rate:g} Hz is past max_pulse_rate '
                                f'{limits.max_pulse_rate:g} Hz')
        steps.append((rate, seconds))
    if not steps:
        raise SettingsError('the profile is empty')
    return steps


def _drive(node, steps, period, limits, listeners):
    publisher = node.create_publisher(Twist, 'winch/cmd_vel', COMMAND_QOS)
    deadline = now_seconds(node) + 15.0
    while publisher.get_subscription_count() < listeners and now_seconds(node) < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if publisher.get_subscription_count() < listeners:
        print(f'error: {publisher.get_subscription_count()} of {listeners} subscriber(s) on '
              'winch/cmd_vel (is stepper_pfm running? the recorder?)', file=sys.stderr)
        return 1
    # A second at rest first, so the recording starts with the motor still.
    steps = [(0.0, 1.0)] + list(steps)
    start = now_seconds(node)
    ends, at = [], 0.0
    for rate, seconds in steps:
        at += seconds
        ends.append((start + at, rate))
    for end, rate in ends:
        print(f'{rate:+.0f} Hz until t = {end - start:.2f} s', flush=True)
        while now_seconds(node) < end:
            message = Twist()
            message.linear.z = pulse_rate_to_speed(rate, limits.depth_per_pulse)
            publisher.publish(message)
            rclpy.spin_once(node, timeout_sec=period)
    for _ in range(5):
        publisher.publish(Twist())
        rclpy.spin_once(node, timeout_sec=period)
    return 0


def main(args=None):
    """Entry point of ``ros2 run tether_mpc open_loop``."""
    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(prog='open_loop', description=__doc__.split('\n')[1])
    parser.add_argument('--profile', default=DEFAULT_PROFILE,
                        help=f'RATE_HZ:SECONDS steps (default "{DEFAULT_PROFILE}")')
    parser.add_argument('--period', type=float, default=0.05, help='command period, s')
    parser.add_argument('--params', action='append', default=[],
                        help='parameter file with the winch limits (depth_per_pulse)')
    parser.add_argument('--wait-for', type=int, default=1, metavar='N',
                        help='subscribers of winch/cmd_vel to wait for (stepper, recorder)')
    options = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        limits = node_settings(collect_parameters(options.params), 'stepper_pfm')[WinchLimits]
        steps = parse_profile(options.profile, limits)
    except SettingsError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    return run_tool(lambda: Node('open_loop'),
                    lambda node: _drive(node, steps, options.period, limits, options.wait_for),
                    argv)
