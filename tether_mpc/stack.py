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
The harness with which the process tests and the benchmarks start and probe the real executables.

:class:`Stack` (node processes, or the one-process ``buoy``, prepared by
:func:`tether_mpc.tools.prepare.prepare`), :class:`Probe` (a node in this process), and the
helpers that run the stack scripts.
"""

import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from .tools.prepare import prepare


PACKAGE = 'tether_mpc'
# The ament index's marker of an installed package, under an install prefix.
AMENT_MARKER = Path('share') / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
NODES = ('sim_plant', 'stepper_pfm', 'depth_sensor', 'dmc_controller', 'trajectory_publisher')
# The executable that runs the NODES in one process (sim_plant left out by NO_SIM_PLANT).
BUOY = 'buoy'
NO_SIM_PLANT = '--no-sim-plant'


def ament_prefix(environ=None):
    """
    Return the install prefix of the package in the ament index, as ``ros2 pkg prefix`` does.

    ``ament_index_python`` answers when it is importable and ``environ`` is the process's own
    (it reads ``os.environ``); otherwise the first prefix of ``AMENT_PREFIX_PATH`` in
    ``environ`` (default ``os.environ``) that holds the ament index's marker of the package.
    None when the package is in no prefix of the index.
    """
    if environ is None:
        try:
            from ament_index_python.packages import get_package_prefix
            from ament_index_python.packages import PackageNotFoundError
        except ImportError:
            pass
        else:
            try:
                return Path(get_package_prefix(PACKAGE))
            except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset
                return None
    environ = os.environ if environ is None else environ
    for prefix in environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and (Path(prefix) / AMENT_MARKER).is_file():
            return Path(prefix)
    return None


def executables_folder(environ=None):
    """
    Return the folder of the package's executables, found the way ``ros2 run`` finds them.

    ``<prefix>/lib/tether_mpc`` of the package's prefix in the ament index (a colcon
    workspace's ``install/tether_mpc``, or ``/opt/ros/jazzy``), when that folder exists; else
    the Python environment's own, ``sys.prefix/lib/tether_mpc`` (the project's ``.venv``, where
    ``pip install -e .`` puts them).
    """
    prefix = ament_prefix(environ)
    if prefix is not None and (prefix / 'lib' / PACKAGE).is_dir():
        return prefix / 'lib' / PACKAGE
    return Path(sys.prefix) / 'lib' / PACKAGE


def executable(name, environ=None):
    """
    Return the path of the package's executable ``name`` (see :func:`executables_folder`).

    Raises
    ------
    FileNotFoundError
        When no such executable is installed there: the message says where it looked.

    """
    folder = executables_folder(environ)
    path = folder / name
    if not path.is_file():
        raise FileNotFoundError(
            f'no executable {name} in {folder} (the prefix of {PACKAGE} in the ament index, '
            f'else {sys.prefix}/lib/{PACKAGE}): build and source the workspace, or run '
            'scripts/test.sh, which installs the package into .venv')
    return str(path)


# What the calibration work takes on the machine the tests' deadlines were written for (the
# 2-core CI machine, idle; 0.37-0.53 s there with a CPU burner on one core), s.
CALIBRATION_REFERENCE = 0.26
CALIBRATION_WORKERS = 2
MAX_TIME_SCALE = 8.0
TIME_SCALE_VARIABLE = 'TETHER_TIME_SCALE'


def _calibration_work():
    total = 0
    for value in range(2_000_000):
        total += value * value % 7
    return total


def measure_time_scale(workers=CALIBRATION_WORKERS, repeats=5):
    """
    Return how much slower than the reference machine this one is now, at least 1.

    ``workers`` forked processes each run the same pure-Python work at once, as the stack's
    processes contend for the cores; the median of ``repeats`` wall times over the
    reference's. A slow CPU and a machine busy with other work both show, since the workers
    must share what cores are left. About a second.
    """
    walls = []
    for _ in range(repeats):
        begun = time.monotonic()
        children = []
        for _ in range(workers):
            child = os.fork()
            if child == 0:  # pragma: no cover (the child)
                try:
                    _calibration_work()
                finally:
                    os._exit(0)
            children.append(child)
        for child in children:
            os.waitpid(child, 0)
        walls.append(time.monotonic() - begun)
    return min(MAX_TIME_SCALE, max(1.0, sorted(walls)[len(walls) // 2] / CALIBRATION_REFERENCE))


def time_scale():
    """
    Return the factor by which the harness stretches its deadlines on this machine.

    ``TETHER_TIME_SCALE`` from the environment (the test session measures it once at its start,
    :func:`measure_time_scale`, and sets it, so a stack that is starting does not slow its own
    measurement); measured now when unset. Only deadlines stretch: a condition met early
    ends the wait as early.
    """
    text = os.environ.get(TIME_SCALE_VARIABLE)
    if text is None:
        os.environ[TIME_SCALE_VARIABLE] = f'{measure_time_scale():.3f}'
        text = os.environ[TIME_SCALE_VARIABLE]
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f'{TIME_SCALE_VARIABLE} must be a number >= 1, got {text!r}') from None
    if not (math.isfinite(value) and 1.0 <= value <= 100.0):
        raise ValueError(f'{TIME_SCALE_VARIABLE} must be a number from 1 to 100, got {text!r}')
    return value


def scaled(seconds):
    """Return a deadline of ``seconds`` on the reference machine, stretched for this one."""
    return seconds * time_scale()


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
                 start_delay=1.0, extra_args=(), one_process=False, env=None):
        self.folder = Path(folder)
        self.namespace = namespace
        self.env = dict(env or {})  # added to every process's environment (libfaketime)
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
                                                start_new_session=True,
                                                env={**ros_env(), **self.env})
        log.close()

    def log(self, name):
        return node_log(self.folder, name)

    def kill(self, name, sig=signal.SIGKILL):
        self.processes[name].send_signal(sig)
        self.processes[name].wait(timeout=scaled(10))

    def stop(self):
        """SIGINT every process still running; return their exit codes (by executable)."""
        for process in self.processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        codes = {}
        for name, process in self.processes.items():
            try:
                codes[name] = process.wait(timeout=scaled(10))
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
        self._results = None  # command_result, once a command is sent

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
        """
        Spin until ``condition()`` is true; return whether it became true in time.

        ``timeout`` is of the reference machine, stretched by :func:`time_scale` here.
        """
        end = time.monotonic() + scaled(timeout)
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return bool(condition())

    def result(self, future, timeout=10.0):
        """Return the result of ``future`` once done, spinning (None if it timed out)."""
        self.spin_until(future.done, timeout)
        return future.result() if future.done() else None

    def command(self, publisher, message, node='trajectory_publisher', timeout=10.0):
        """
        Publish a command until ``node`` answers it taken on ``command_result``; return the answer.

        A planner that has not heard a depth yet refuses a depth command ("no depth reading
        yet"): the command is sent again until one is taken, so a test waits on that instead of
        sleeping for the depth to arrive. Any other refusal is returned as it is (None: no
        answer in time).
        """
        import json
        from std_msgs.msg import String
        from .nodes.qos import RESULT_QOS
        if self._results is None:
            self._results = self.record(String, 'command_result', RESULT_QOS,
                                        lambda m: json.loads(m.data))
        topic = publisher.topic_name.rsplit('/', 1)[-1]
        end = time.monotonic() + scaled(timeout)
        while time.monotonic() < end:
            seen = len(self._results)
            publisher.publish(message)
            self.spin_until(lambda: any(answer['node'] == node and answer['command'] == topic
                                        for _, answer in self._results[seen:]), 1.0)
            answers = [answer for _, answer in self._results[seen:]
                       if answer['node'] == node and answer['command'] == topic]
            if answers and (answers[-1]['accepted']
                            or 'no depth reading yet' not in answers[-1]['reason']):
                return answers[-1]
        return None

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
    deadline = time.monotonic() + scaled(timeout)
    while time.monotonic() < deadline and script.poll() is None and 'plan 1' not in node_log(
            Path(out) / 'logs', 'trajectory_publisher'):
        time.sleep(0.1)
    return script


def run_cast_script(*args, timeout=120, env=None):
    """Run scripts/run_cast.sh to its end; return the CompletedProcess."""
    return subprocess.run(['bash', str(SCRIPTS / 'run_cast.sh'), '--quiet', *args],
                          env=env or ros_env(), capture_output=True, text=True,
                          timeout=scaled(timeout))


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
