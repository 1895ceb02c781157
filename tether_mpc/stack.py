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
One run's checked parameters and cast, and the harness that starts and probes node processes.

Usage (``scripts/run_cast.sh`` calls it before starting any node)::

    python -m tether_mpc.stack --out DIR [--cast CAST.yaml] [--params P.yaml]...
        [--set NODE.PARAM=VALUE]... [--start-delay S]

Also :class:`Stack` (node processes) and :class:`Probe` (a node in this process), with which
the integration tests and the benchmarks drive the real executables.

Writes ``DIR/params.yaml`` (the shipped defaults, then each ``--params`` file, then each
``--set``, every node keyed ``/**/NODE`` so it matches in any namespace) and ``DIR/cast.yaml``,
checks both exactly as the nodes will, and prints the cast's length in seconds. Bad input
exits with status 2 and the reason, before anything has started.
"""

import argparse
import math
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

from .core.settings import SettingsError
from .core.trajectory import CastPlanError
from .core.trajectory import Trajectory
from .params import check_nodes
from .params import collect_parameters
from .params import config_dir
from .params import load_cast
from .params import NODE_KEY
from .params import NODE_SETTINGS
from .params import node_settings
from .params import render_parameter_file


def prepare(out, cast=None, params=(), overrides=(), start_delay=None):
    """
    Write ``out/params.yaml`` (and ``out/cast.yaml``); return the cast's length, s (0 if none).

    Raises
    ------
    SettingsError, CastPlanError
        For a parameter or cast the nodes would refuse.

    """
    files = [os.path.join(config_dir(), 'tether_mpc.yaml')] + list(params)
    extra = list(overrides)
    os.makedirs(out, exist_ok=True)
    duration = 0.0
    if cast:
        cast_copy = os.path.abspath(os.path.join(out, 'cast.yaml'))
        if os.path.abspath(cast) != cast_copy:
            try:
                shutil.copyfile(cast, cast_copy)
            except OSError as error:
                raise CastPlanError(f'cannot read cast plan {cast}: {error.strerror}') from None
        extra.append(f'trajectory_publisher.cast_file={cast_copy}')
    if start_delay is not None:
        extra.append(f'trajectory_publisher.start_delay={float(start_delay)!r}')
    merged = collect_parameters(files, extra)
    check_nodes(merged)
    for node in NODE_SETTINGS:
        node_settings(merged, node)
    if cast:
        duration = Trajectory.from_settings(
            load_cast(cast), node_settings(merged, 'trajectory_publisher')).duration
    with open(os.path.join(out, 'params.yaml'), 'w', encoding='utf-8') as stream:
        stream.write('# Parameters of this run: the defaults, the --params files, the --set '
                     'values.\n')
        stream.write(render_parameter_file(merged, node_key=NODE_KEY))
    return duration


EXECUTABLES = Path(sys.prefix) / 'lib' / 'tether_mpc'
NODES = ('sim_plant', 'stepper_pfm', 'depth_sensor', 'dmc_controller', 'trajectory_publisher')
# The executable that runs the NODES in one process (sim_plant left out by NO_SIM_PLANT).
BUOY = 'buoy'
NO_SIM_PLANT = '--no-sim-plant'


def executable(name):
    """Path of an installed executable of the package."""
    return str(EXECUTABLES / name)


def node_log(folder, name):
    """
    Return what node ``name`` logged in ``folder``: its ``NAME.log``, or its lines of ``buoy.log``.

    In one process every node logs to the buoy's log, each line under its node's logger name
    (``[stepper_pfm]``, or ``[namespace.stepper_pfm]``).
    """
    own = Path(folder) / f'{name}.log'
    if own.exists() or not (Path(folder) / f'{BUOY}.log').exists():
        return own.read_text() if own.exists() else ''
    tag = re.compile(r'\[(?:[^\]\s]*\.)?' + re.escape(name) + r'\]: ')
    return ''.join(line for line in (Path(folder) / f'{BUOY}.log').read_text().splitlines(True)
                   if tag.search(line))


class Stack:
    """
    Some of the nodes in one namespace, as separate processes or (``one_process``) in one.

    With ``one_process`` the :data:`NODES` asked for run in one ``buoy`` process (all of them,
    or all but sim_plant); any other node (the recorder, the player) in its own.
    """

    def __init__(self, folder, namespace, nodes=NODES, cast=None, params=(), sets=(),
                 start_delay=1.0, extra_args=(), one_process=False):
        self.folder = Path(folder)
        self.namespace = namespace
        prepare(str(self.folder), cast, params, sets, start_delay)
        self.processes = {}
        inside = [name for name in nodes if name in NODES] if one_process else []
        if inside:
            if set(NODES) - set(inside) - {'sim_plant'}:
                raise ValueError(f'one process runs {", ".join(NODES)} (sim_plant optional), '
                                 f'not {", ".join(inside)}')
            self.start(BUOY, extra_args, [] if 'sim_plant' in inside else [NO_SIM_PLANT])
        for name in nodes:
            if name not in inside:
                self.start(name, extra_args)

    def start(self, name, extra_args=(), options=()):
        log = open(self.folder / f'{name}.log', 'w')
        command = [executable(name), *options, '--ros-args', '--params-file',
                   str(self.folder / 'params.yaml'), '-r', f'__ns:={self.namespace}',
                   *extra_args]
        self.processes[name] = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                                start_new_session=True, env=ros_env())
        log.close()

    def log(self, name):
        return node_log(self.folder, name)

    def kill(self, name, sig=signal.SIGKILL):
        self.processes[name].send_signal(sig)
        self.processes[name].wait(timeout=10)

    def stop(self):
        """SIGINT every process still running; return their exit codes (by executable)."""
        for process in self.processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        codes = {}
        for name, process in self.processes.items():
            try:
                codes[name] = process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                codes[name] = process.wait()
        return codes


class Probe:
    """A node in this process that records topics and publishes commands (tests, benchmarks)."""

    def __init__(self, namespace, name='probe'):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(name, namespace=namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.records = {}

    def record(self, message_type, topic, qos, field=lambda m: m.data):
        """Record ``(time, field(message))`` of each message on ``topic``."""
        rows = self.records.setdefault(topic, [])
        self.node.create_subscription(
            message_type, topic, lambda m: rows.append((time.monotonic(), field(m))), qos)
        return rows

    def publisher(self, message_type, topic, qos):
        return self.node.create_publisher(message_type, topic, qos)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def spin_until(self, condition, timeout):
        """Spin until ``condition()`` is true; return whether it became true in time."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return bool(condition())

    def result(self, future, timeout=10.0):
        """Return the result of ``future`` once done, spinning (None if it timed out)."""
        self.spin_until(future.done, timeout)
        return future.result() if future.done() else None

    def parameter_client(self, node_name):
        """Return an AsyncParameterClient of ``node_name`` (in the probe's namespace), ready."""
        from rclpy.parameter_client import AsyncParameterClient
        client = AsyncParameterClient(self.node, node_name)
        self.spin_until(lambda: client.services_are_ready(), 20.0)
        return client

    def wait_for_subscriber(self, publisher, timeout=10.0, count=1):
        return self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


SCRIPTS = Path(__file__).resolve().parents[1] / 'scripts'


def start_cast_script(out, *args, timeout=40.0, env=None):
    """Start scripts/run_cast.sh into ``out``; return the process once the cast has begun."""
    script = subprocess.Popen(
        ['bash', str(SCRIPTS / 'run_cast.sh'), '--quiet', '--out', str(out), *args],
        env=env or ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and script.poll() is None and 'plan 1' not in node_log(
            Path(out) / 'logs', 'trajectory_publisher'):
        time.sleep(0.1)
    return script


def run_cast_script(*args, timeout=120, env=None):
    """Run scripts/run_cast.sh to its end; return the CompletedProcess."""
    return subprocess.run(['bash', str(SCRIPTS / 'run_cast.sh'), '--quiet', *args],
                          env=env or ros_env(), capture_output=True, text=True, timeout=timeout)


def processes_of(run_folder):
    """Return the PIDs of processes still running a stack prepared in ``run_folder``."""
    found = subprocess.run(['pgrep', '-f', str(Path(run_folder) / 'params.yaml')],
                           capture_output=True, text=True)
    return [int(pid) for pid in found.stdout.split()]


def last(rows, default=math.nan):
    """Return the last recorded value."""
    return rows[-1][1] if rows else default


def ros_env():
    """Environment for a child process: this run's domain, discovery kept on this host."""
    env = dict(os.environ)
    if env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or 'ROS_DOMAIN_ID' not in env:
        raise RuntimeError('set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID '
                           'before starting nodes')
    return env


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.stack',
                                     description='Check and write the parameters of one run.')
    parser.add_argument('--out', required=True, help='run folder')
    parser.add_argument('--cast', help='cast plan YAML file')
    parser.add_argument('--params', action='append', default=[], help='parameter file')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    parser.add_argument('--start-delay', type=float, help='seconds before the cast starts')
    args = parser.parse_args(argv)
    try:
        duration = prepare(args.out, args.cast, args.params, args.set, args.start_delay)
    except (SettingsError, CastPlanError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'{duration:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
