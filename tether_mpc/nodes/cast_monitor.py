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
``cast_monitor``: watch a running cast, show its progress, and score it when it ends.

Usage::

    cast_monitor --out DIR [--params P.yaml] [--timeout S] [--quiet] [--ros-args ...]

Records what the stack publishes (``depth``, ``depth_setpoint``, ``winch/pulse_rate``,
``cast_state``, ``controller_status`` and, with the simulator, ``sim/true_depth``), prints a
progress line each second, and when the first plan it sees is done writes ``DIR/samples.csv``
and ``DIR/summary.json``: the offline simulator's summary fields, computed from the messages.
Exit status 0 when the cast finished, 1 on timeout, 130 on Ctrl-C.
"""

import argparse
import json
import math
import os
import sys

import rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String

from .clock import now_seconds
from .process import run_tool
from .qos import COMMAND_QOS
from .qos import deep
from .qos import LATCHED_QOS
from .qos import SENSOR_QOS
from ..core.cast_state import parse_cast_state
from ..io.params import collect_parameters
from ..io.runs import PlanTracker
from ..io.runs import score
from ..io.runs import SIGNALS
from ..io.runs import write_samples

TAIL = 0.3  # s recorded after the plan ends, so its last samples have a next pulse rate


class CastMonitorNode(Node):
    """Records the stack's streams and scores the first plan when it is done."""

    def __init__(self, quiet=False):
        super().__init__('cast_monitor')
        self.quiet = quiet
        self.records = {name: [] for name in SIGNALS}
        self.tracker = PlanTracker()
        self.status = {}
        self.latest = {}
        for name, topic in SIGNALS.items():
            qos = COMMAND_QOS if name == 'setpoint' else SENSOR_QOS
            self.create_subscription(Float64, topic, self._recorder(name), deep(qos))
        self.create_subscription(String, 'cast_state', self.on_cast_state, LATCHED_QOS)
        self.create_subscription(String, 'controller_status', self.on_status, LATCHED_QOS)
        # Not read: listening tells trajectory_publisher (wait_for_subscribers) that the
        # monitor is connected before the cast starts.
        self.create_subscription(Float64MultiArray, 'depth_setpoint_preview', lambda _: None,
                                 COMMAND_QOS)
        self.create_timer(1.0, self.show_progress)

    def _recorder(self, name):
        record = self.records[name]

        def callback(message):
            now = now_seconds(self)
            record.append((now, message.data))
            self.latest[name] = message.data
        return callback

    def on_status(self, message):
        try:
            status = json.loads(message.data)
        except (ValueError, RecursionError):
            status = None
        if isinstance(status, dict):
            self.status = status
        else:
            self.get_logger().warning('controller_status refused: not a JSON object',
                                      throttle_duration_sec=2.0)

    def on_cast_state(self, message):
        try:
            state = parse_cast_state(message.data)
        except ValueError as error:
            self.get_logger().warning(f'cast_state refused: {error}', throttle_duration_sec=2.0)
            return
        self.tracker.update(state, now_seconds(self))

    def finished(self):
        """Return True once the first plan is done and its tail recorded."""
        done_at = self.tracker.done_at
        return done_at is not None and now_seconds(self) - done_at >= TAIL

    def show_progress(self):
        if self.quiet or 'depth' not in self.latest:
            return
        state = self.tracker.latest
        depth = self.latest['depth']
        setpoint = self.latest.get('setpoint', math.nan)
        print(f'[{state.get("state", "waiting")} {state.get("segment", 0)}/'
              f'{state.get("segments", 0)}] depth {depth:7.3f} m  setpoint {setpoint:7.3f} m  '
              f'error {depth - setpoint:+.3f} m  rate {self.latest.get("pulse_rate", 0.0):7.1f} '
              f'Hz  controller: {self.status.get("state", "?")}', flush=True)

    def summary(self, parameters):
        """Return ``(run, summary)`` of the first plan."""
        run, summary = score(self.records, self.tracker, parameters, self.status)
        summary['namespace'] = self.get_namespace()
        return run, summary


def _parser():
    parser = argparse.ArgumentParser(prog='cast_monitor', description=__doc__.split('\n')[1])
    parser.add_argument('--out', help='folder for samples.csv and summary.json')
    parser.add_argument('--params', action='append', default=[],
                        help='the parameter file(s) the stack runs with (for the summary)')
    parser.add_argument('--timeout', type=float, default=3600.0,
                        help='give up after this many seconds (default 3600)')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    return parser


def main(args=None):
    """Entry point of ``ros2 run tether_mpc cast_monitor``."""
    argv = sys.argv if args is None else args
    options = _parser().parse_args(remove_ros_args(argv)[1:])
    parameters = collect_parameters(options.params)
    return run_tool(lambda: CastMonitorNode(options.quiet),
                    lambda node: _monitor(node, options, parameters), argv)


def _monitor(node, options, parameters):
    # The timeout does not run while a latched safety hold pauses the cast: an operator may
    # free the payload and release it (winch/stop false), and the cast then goes on.
    deadline = now_seconds(node) + options.timeout
    paused = False
    while rclpy.ok(context=node.context) and not node.finished() and (
            now_seconds(node) < deadline):
        before = now_seconds(node)
        rclpy.spin_once(node, timeout_sec=0.1)
        if node.tracker.paused:
            deadline += now_seconds(node) - before
        if node.tracker.paused != paused:
            paused = node.tracker.paused
            print('cast_monitor: the cast is paused by a latched safety hold; it goes on once '
                  'released (winch/stop false)' if paused else 'cast_monitor: the cast goes on',
                  file=sys.stderr, flush=True)
    if not node.finished():
        print('cast_monitor: timed out before the cast was done', file=sys.stderr)
        return 1
    run, summary = node.summary(parameters)
    if options.out:
        os.makedirs(options.out, exist_ok=True)
        write_samples(run, os.path.join(options.out, 'samples.csv'))
        with open(os.path.join(options.out, 'summary.json'), 'w', encoding='utf-8') as stream:
            json.dump(summary, stream, indent=1, sort_keys=True)
    print(json.dumps(summary, sort_keys=True), flush=True)
    return 0
