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

"""Start the package's real node processes and watch them from a probe node (no mocks)."""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from tether_mpc.stack import prepare

EXECUTABLES = Path(sys.prefix) / 'lib' / 'tether_mpc'
NODES = ('sim_plant', 'stepper_pfm', 'depth_sensor', 'dmc_controller', 'trajectory_publisher')


def executable(name):
    """Path of an installed executable of the package."""
    return str(EXECUTABLES / name)


class Stack:
    """Some of the nodes, as separate processes, in one namespace."""

    def __init__(self, folder, namespace, nodes=NODES, cast=None, params=(), sets=(),
                 start_delay=1.0, extra_args=()):
        self.folder = Path(folder)
        self.namespace = namespace
        prepare(str(self.folder), cast, params, sets, start_delay)
        self.processes = {}
        for name in nodes:
            self.start(name, extra_args)

    def start(self, name, extra_args=()):
        log = open(self.folder / f'{name}.log', 'w')
        command = [executable(name), '--ros-args', '--params-file',
                   str(self.folder / 'params.yaml'), '-r', f'__ns:={self.namespace}',
                   *extra_args]
        self.processes[name] = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                                start_new_session=True)
        log.close()

    def log(self, name):
        return (self.folder / f'{name}.log').read_text()

    def kill(self, name, sig=signal.SIGKILL):
        self.processes[name].send_signal(sig)
        self.processes[name].wait(timeout=10)

    def stop(self):
        """SIGINT every node still running; return their exit codes."""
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
    """A node in the test process that records topics and publishes commands."""

    def __init__(self, namespace, name='probe'):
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

    def wait_for_subscriber(self, publisher, timeout=10.0):
        return self.spin_until(lambda: publisher.get_subscription_count() > 0, timeout)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def last(rows, default=math.nan):
    """Return the last recorded value."""
    return rows[-1][1] if rows else default


def ros_env():
    """Environment for a child process: this test run's domain, discovery on this host."""
    env = dict(os.environ)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    return env
