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
import csv
import json
import math
import os
import signal
import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Float64
from std_msgs.msg import String

from .common import COMMAND_QOS
from .common import LATCHED_QOS
from .common import now_seconds
from .common import SENSOR_QOS
from ..core.dmc import DmcSettings
from ..core.metrics import summarize
from ..core.plant import PlantSettings
from ..core.settings import WinchLimits
from ..core.trajectory import DONE
from ..core.trajectory import HOLDING
from ..params import collect_parameters
from ..params import node_settings

SIGNALS = {'depth': 'depth', 'true_depth': 'sim/true_depth', 'setpoint': 'depth_setpoint',
           'pulse_rate': 'winch/pulse_rate'}
TAIL = 0.3  # s recorded after the plan ends, so its last samples have a next pulse rate


class RecordedRun:
    """A run rebuilt from messages, with the attributes the plots and metrics use."""

    def __init__(self, time, setpoint, measured_depth, true_depth, pulse_rate, hold_mask,
                 max_pulse_rate):
        self.time = time
        self.setpoint = setpoint
        self.measured_depth = measured_depth
        self.true_depth = true_depth
        self.pulse_rate = pulse_rate
        self.hold_mask = hold_mask
        self.max_pulse_rate = max_pulse_rate


def rebuild_run(records, holds, plan_start, plan_end, max_pulse_rate):
    """
    Put the recorded streams on the depth readings' times within the plan.

    Parameters
    ----------
    records : dict
        ``{signal: [(receive_time, value), ...]}`` for the names in :data:`SIGNALS`.
    holds : list of (float, float)
        Hold intervals, s.
    plan_start, plan_end : float
        The plan's time span, s.
    max_pulse_rate : float
        Pulse limit, Hz.

    Returns
    -------
    RecordedRun

    """
    def stream(name):
        values = np.array(records.get(name) or [(math.nan, math.nan)], dtype=float)
        return values[:, 0], values[:, 1]

    depth_t, depth = stream('depth')
    keep = (depth_t >= plan_start) & (depth_t < plan_end)
    time, measured = depth_t[keep], depth[keep]
    if time.size < 2:
        raise ValueError('fewer than 2 depth readings during the plan')
    setpoint = np.interp(time, *stream('setpoint'))
    true_t, true_v = stream('true_depth')
    true_depth = np.interp(time, true_t, true_v) if np.isfinite(true_t).any() else None
    rate_t, rate_v = stream('pulse_rate')
    # The rate applied from each reading to the next: the last one reported before the next.
    following = np.append(time[1:], time[-1] + np.median(np.diff(time)))
    index = np.searchsorted(rate_t, following, side='left') - 1
    pulse_rate = np.where(index >= 0, rate_v[np.clip(index, 0, None)], 0.0)
    hold_mask = np.zeros(time.shape, bool)
    for start, end in holds:
        hold_mask |= (time >= start) & (time < end)
    return RecordedRun(time - plan_start, setpoint, measured,
                       measured if true_depth is None else true_depth, pulse_rate, hold_mask,
                       max_pulse_rate)


def write_samples(run, path):
    """Write a run's samples as CSV (time from the plan start, s)."""
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['time_s', 'setpoint_m', 'depth_m', 'true_depth_m', 'pulse_rate_hz',
                         'holding'])
        for row in zip(run.time, run.setpoint, run.measured_depth, run.true_depth,
                       run.pulse_rate, run.hold_mask):
            writer.writerow([f'{row[0]:.4f}', f'{row[1]:.6f}', f'{row[2]:.6f}', f'{row[3]:.6f}',
                             f'{row[4]:.3f}', int(row[5])])


def read_samples(path, max_pulse_rate):
    """Read ``samples.csv`` back as a :class:`RecordedRun`."""
    data = np.genfromtxt(path, delimiter=',', names=True)
    return RecordedRun(data['time_s'], data['setpoint_m'], data['depth_m'],
                       data['true_depth_m'], data['pulse_rate_hz'], data['holding'] > 0,
                       max_pulse_rate)


class CastMonitorNode(Node):
    """Records the stack's streams and scores the first plan when it is done."""

    def __init__(self, quiet=False):
        super().__init__('cast_monitor')
        self.quiet = quiet
        self.records = {name: [] for name in SIGNALS}
        self.plan = None        # the first plan seen: its cast_state
        self.holds = set()
        self.done_at = None
        self.status = {}
        self.latest = {}
        for name, topic in SIGNALS.items():
            qos = COMMAND_QOS if name == 'setpoint' else SENSOR_QOS
            self.create_subscription(Float64, topic, self._recorder(name), qos)
        self.create_subscription(String, 'cast_state', self.on_cast_state, LATCHED_QOS)
        self.create_subscription(String, 'controller_status', self.on_status, LATCHED_QOS)
        self.create_timer(1.0, self.show_progress)

    def _recorder(self, name):
        record = self.records[name]

        def callback(message):
            now = now_seconds(self)
            record.append((now, message.data))
            self.latest[name] = message.data
        return callback

    def on_status(self, message):
        self.status = json.loads(message.data)

    def on_cast_state(self, message):
        state = json.loads(message.data)
        self.latest['state'] = state
        if state.get('plan', 0) < 1:
            return
        if self.plan is None:
            self.plan = state
        if state['plan'] != self.plan['plan']:
            return
        if state['state'] == HOLDING:
            self.holds.add((state['hold_start'], state['hold_end']))
        if state['state'] == DONE and self.done_at is None:
            self.done_at = now_seconds(self)
            self.plan = state

    def finished(self):
        """Return True once the first plan is done and its tail recorded."""
        return self.done_at is not None and now_seconds(self) - self.done_at >= TAIL

    def show_progress(self):
        if self.quiet or 'depth' not in self.latest:
            return
        state = self.latest.get('state', {})
        depth = self.latest['depth']
        setpoint = self.latest.get('setpoint', math.nan)
        print(f'[{state.get("state", "waiting")} {state.get("segment", 0)}/'
              f'{state.get("segments", 0)}] depth {depth:7.3f} m  setpoint {setpoint:7.3f} m  '
              f'error {depth - setpoint:+.3f} m  rate {self.latest.get("pulse_rate", 0.0):7.1f} '
              f'Hz  controller: {self.status.get("state", "?")}', flush=True)

    def summary(self, parameters):
        """Return ``(run, summary)`` of the first plan."""
        max_rate = node_settings(parameters, 'stepper_pfm')[WinchLimits].max_pulse_rate
        run = rebuild_run(self.records, sorted(self.holds), self.plan['plan_start'],
                          self.plan['plan_end'], max_rate)
        has_truth = bool(self.records['true_depth'])
        summary = summarize(run.time, run.setpoint, run.measured_depth, run.pulse_rate,
                            run.max_pulse_rate, run.true_depth if has_truth else None,
                            run.hold_mask)
        dmc = node_settings(parameters, 'dmc_controller')[DmcSettings]
        plant = node_settings(parameters, 'sim_plant')[PlantSettings]
        summary.update(controller=self.status.get('mode', dmc.mode), seed=plant.seed,
                       control_period_s=dmc.control_period,
                       qp_solves=self.status.get('qp_solves'),
                       qp_fallbacks=self.status.get('qp_fallbacks'),
                       namespace=self.get_namespace(), plan_source=self.plan.get('source'))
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
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    node = CastMonitorNode(options.quiet)
    status = 1
    try:
        deadline = now_seconds(node) + options.timeout
        while rclpy.ok() and not node.finished() and now_seconds(node) < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if node.finished():
            run, summary = node.summary(parameters)
            if options.out:
                os.makedirs(options.out, exist_ok=True)
                write_samples(run, os.path.join(options.out, 'samples.csv'))
                with open(os.path.join(options.out, 'summary.json'), 'w',
                          encoding='utf-8') as stream:
                    json.dump(summary, stream, indent=1, sort_keys=True)
            print(json.dumps(summary, sort_keys=True), flush=True)
            status = 0
        else:
            print('cast_monitor: timed out before the cast was done', file=sys.stderr)
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status
