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
Signals and the run loop: run nodes until Ctrl-C or SIGTERM, the motor stopped first.

rclpy's own signal handlers would shut the context down before a node could command a stop,
so ours only note the signal and a timer raises KeyboardInterrupt in the spin; each node then
calls :meth:`~tether_mpc.nodes.settings_node.SettingsNode.stop_safely` while it can still
publish. On Ctrl-C the spin may also raise ExternalShutdownException: both end the run alike.
"""

import os
import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from .clock import STEADY_CLOCK
from .settings_node import StartupError

# How often the run loop looks for a stop request: a signal's Python handler runs only when the
# executor's wait returns, so this bounds how long Ctrl-C takes to act.
STOP_CHECK_PERIOD = 0.2  # s

_stop_requested = []
# The process that started this one, when it asked to be outlived by nobody (the stack scripts
# set TETHER_EXIT_WITH_PARENT=1): a node whose script is gone stops as on Ctrl-C.
_PARENT = os.getppid() if os.environ.get('TETHER_EXIT_WITH_PARENT') == '1' else None


def parent_gone():
    """Return True when the process that started this one (and asked for it) has gone."""
    return _PARENT is not None and os.getppid() != _PARENT


def _interrupt(signum, frame):
    # Only noted here: the stop is raised from a timer callback, between callbacks, so that
    # no callback (a bag write, a serial line) is cut in the middle. One clean stop: a second
    # signal during shutdown must not cut it short.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _stop_requested.append(signum)


def _check_stop():
    if _stop_requested:
        raise KeyboardInterrupt
    if parent_gone():
        rclpy.logging.get_logger('tether_mpc').warning(
            f'the process that started this one (pid {_PARENT}) is gone: stopping')
        raise KeyboardInterrupt


def node_usage(node_class):
    """Return a node executable's ``--help`` text: what it does and its parameters."""
    doc = sys.modules[node_class.__module__].__doc__ or ''
    lines = [f'usage: ros2 run tether_mpc {node_class.NAME} [--ros-args -p NAME:=VALUE '
             '| --params-file FILE | -r __ns:=/NAMESPACE ...]', '', doc.strip(), '',
             'Parameters:']
    for cls in node_class.SETTINGS:
        for name, (default, spec) in cls.specs().items():
            lines.append(f'  {name} (default {default!r}): {spec.describe()}'
                         + ('' if spec.runtime else ' [read-only while running]'))
    return '\n'.join(lines)


def run(node_class, args=None):
    """Run one node until Ctrl-C or SIGTERM; return the exit status (2: it cannot start)."""
    argv = sys.argv if args is None else args
    extra = remove_ros_args(argv)[1:]
    if extra:
        wanted = set(extra) <= {'-h', '--help'}
        print(node_usage(node_class) if wanted else
              f'{node_class.NAME}: unknown argument(s) {" ".join(extra)} (parameters go after '
              '--ros-args; see --help)', file=sys.stdout if wanted else sys.stderr)
        return 0 if wanted else 2
    return run_nodes((node_class,), argv)


def run_nodes(node_classes, argv):
    """
    Run nodes in one process on one executor until Ctrl-C or SIGTERM; return the exit status.

    Parameters
    ----------
    node_classes : sequence of type
        SettingsNode subclasses, made in this order and stopped in this order (the motor's
        first), each given the process's ROS arguments.
    argv : list of str
        The process's arguments (its ROS arguments after ``--ros-args``).

    Returns
    -------
    int
        0 after a stop, 2 when a node cannot start (the others are then stopped).

    """
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    # Every node reads the process's ROS arguments as its own, so that it knows which
    # parameters it was given (rclpy does not tell): the same as a node of its own process.
    options = {'cli_args': list(argv[1:]), 'use_global_arguments': False}
    executor = SingleThreadedExecutor()
    nodes = []
    status = 0
    try:
        for node_class in node_classes:
            current = node_class.NAME
            nodes.append(node_class(**options))
            executor.add_node(nodes[-1])
        nodes[0].create_timer(STOP_CHECK_PERIOD, _check_stop)
        executor.spin()
    except StartupError as error:
        rclpy.logging.get_logger(current).fatal(str(error))
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            _stop_all(nodes)
        finally:
            executor.shutdown()
            rclpy.try_shutdown()
    return status


def _stop_all(nodes):
    """Stop each node safely and destroy it, in order; every one, whatever the others do."""
    if not nodes:
        return
    try:
        nodes[0].stop_safely()
    finally:
        nodes[0].destroy_node()
        _stop_all(nodes[1:])


def run_tool(make_node, body, args):
    """
    Run a command-line tool as a node: ``body(node)`` returns the exit status.

    Ctrl-C or SIGTERM ends it with status 130; the node and context are always cleaned up.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    node = make_node()
    node.create_timer(STOP_CHECK_PERIOD, _check_stop, clock=STEADY_CLOCK)
    try:
        return body(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
