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
What every node shares: parameters declared from the core's settings, QoS, and the run loop.

Each tunable is declared from its :class:`~tether_mpc.core.settings.Spec`: the description
carries the unit and range, the range is also a ROS range, and settings that are unsafe to
change while running are read-only. A value the settings refuse (at start or by a parameter
update) is refused with the settings' own message; at start the node then exits with status 2.
"""

import array
import fcntl
import json
import math
import os
import re
import signal
import sys
import tempfile
import time

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock
from rclpy.clock import ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import qos_profile_sensor_data
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import MultiArrayDimension
from std_msgs.msg import String

from ..core.settings import SettingsError
from ..params import NODE_SETTINGS

# Sensor streams: newest wins, a lost sample is replaced by the next one.
SENSOR_QOS = qos_profile_sensor_data
# Commands and setpoints: every one delivered, in order.
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# What a node takes commands on: keep all, so that no command is dropped in DDS without a word.
COMMAND_QUEUE_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                               reliability=ReliabilityPolicy.RELIABLE)
# State that a late subscriber must still get (the cast state, the controller status).
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Answers to commands: every one delivered; a sender that joins late has missed its own anyway.
RESULT_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


def deep(qos, depth=200):
    """Return ``qos`` with a deep queue, for listeners that must not drop samples when busy."""
    return QoSProfile(history=qos.history, depth=max(qos.depth, depth),
                      reliability=qos.reliability, durability=qos.durability)


# Parameters every rclpy node declares by itself.
USE_SIM_TIME = 'use_sim_time'
_ROS_PARAMETERS = {USE_SIM_TIME, 'start_type_description_service'}
# Every node's timers run on this clock.
STEADY_CLOCK = Clock(clock_type=ClockType.STEADY_TIME)
# Where nodes hold the lock on their name (per domain), and how often they look for a
# namesake in the graph.
NAME_LOCK_DIR = os.path.join(tempfile.gettempdir(), 'tether_mpc-nodes')
UNIQUE_CHECK_PERIOD = 1.0  # s


_PREVIEW_LABEL = re.compile(r'^depth_setpoint_m every ([0-9.eE+-]+) s$')


def preview_message(values, spacing):
    """
    Wrap preview setpoints (m, ``spacing`` s apart, the first one now) as Float64MultiArray.

    The spacing travels in the dimension label, ``depth_setpoint_m every 0.05 s``.
    """
    message = Float64MultiArray()
    message.layout.dim = [MultiArrayDimension(
        label=f'depth_setpoint_m every {spacing!r} s', size=len(values), stride=len(values))]
    # An array.array of doubles is taken as is; a list is checked element by element.
    message.data = array.array('d', values)
    return message


def preview_from_message(message):
    """Return ``(values, spacing)`` of a preview message; raise ValueError if malformed."""
    dims = message.layout.dim
    match = _PREVIEW_LABEL.match(dims[0].label) if len(dims) == 1 else None
    if match is None:
        raise ValueError('preview layout must be one dimension labelled '
                         '"depth_setpoint_m every <spacing> s"')
    spacing = float(match.group(1))
    if not spacing > 0.0 or len(message.data) < 2:
        raise ValueError('preview needs a positive spacing and at least 2 setpoints')
    return message.data, spacing


class ThrottledWarnings:
    """
    Warn at most once per ``period`` seconds for each kind of trouble, counting the rest.

    rclpy's own throttle is per call site, so a NaN would hide a range error after it.
    """

    def __init__(self, node, period=2.0):
        self.node = node
        self.period = period
        self._last = {}
        self._hidden = {}

    def warn(self, kind, text):
        now = now_seconds(self.node)
        if now - self._last.get(kind, -math.inf) < self.period:
            self._hidden[kind] = self._hidden.get(kind, 0) + 1
            return
        hidden = self._hidden.pop(kind, 0)
        self._last[kind] = now
        self.node.get_logger().warning(text + (f' ({hidden} more like it not shown)'
                                               if hidden else ''))


class StartupError(Exception):
    """The node cannot start with what it was given; the message says why."""


def _descriptor(default, spec):
    descriptor = ParameterDescriptor(description=spec.describe(), read_only=not spec.runtime)
    if isinstance(default, bool) or isinstance(default, str):
        if spec.choices:
            descriptor.additional_constraints = 'one of: ' + ', '.join(spec.choices)
        return descriptor
    if isinstance(default, int):
        if spec.low is not None and spec.high is not None:
            descriptor.integer_range = [IntegerRange(from_value=int(spec.low),
                                                     to_value=int(spec.high), step=1)]
        return descriptor
    if isinstance(default, float) and spec.low is not None and spec.high is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return descriptor


def now_seconds(node=None):
    """
    Return steady time in seconds (CLOCK_MONOTONIC: one clock for every process on the buoy).

    Every watchdog, timer, plan and stop runs on it, never on the ROS clock: a client can stop
    the ROS clock (``use_sim_time`` with no ``/clock``), but not this one. Message stamps and
    recorded times stay on the ROS clock.
    """
    return time.monotonic()


class SettingsNode(Node):
    """
    A node whose parameters are the settings classes ``NODE_SETTINGS[NAME]`` declare.

    ``self.settings[cls]`` holds the current, validated settings. Subclasses set ``NAME`` and
    override :meth:`apply_settings` to take run-time changes.
    """

    NAME = ''

    def __init__(self):
        # The type description service only serves tools that discover types at run time;
        # every entity a node has costs CPU on each wake-up of the executor.
        super().__init__(self.NAME, parameter_overrides=[
            Parameter('start_type_description_service', value=False)])
        self._name_lock = self._claim_name()  # before anything else can act
        self.settings = {}
        self._owner = {}
        for cls in NODE_SETTINGS[self.NAME]:
            values = {}
            for name, (default, spec) in cls.specs().items():
                values[name] = self._declare(cls, name, default, spec)
                self._owner[name] = cls
            try:
                self.settings[cls] = cls.from_mapping(values)
            except SettingsError as error:
                raise StartupError(f'{self.get_name()}: {error}') from None
        self._refuse_unknown_overrides()
        if self.get_parameter(USE_SIM_TIME).value:
            raise StartupError(f'{self.get_name()}: {USE_SIM_TIME} is not supported: the winch '
                               'runs on the system clock')
        self.add_pre_set_parameters_callback(self._doubles_stay_doubles)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.warnings = ThrottledWarnings(self)
        self._command_counts = {}
        # Made now, not at the first answer: a sender waits to be matched with it before sending.
        self._result_pub = self.create_publisher(String, 'command_result', RESULT_QOS)
        self.create_timer(UNIQUE_CHECK_PERIOD, self._check_unique)

    def _claim_name(self):
        # Two stacks in one namespace and domain would each obey the other's commands. DDS
        # stays on this machine, so a lock file per domain and node name tells the node that
        # was there first from the newcomer at once (the graph cannot: both appear in it
        # together), and the kernel frees it however the holder ends.
        name = self.get_fully_qualified_name()
        domain = os.environ.get('ROS_DOMAIN_ID', '0')
        try:
            os.makedirs(NAME_LOCK_DIR, mode=0o1777, exist_ok=True)
            path = os.path.join(NAME_LOCK_DIR, f'domain{domain}{name.replace("/", "%")}')
            handle = open(path, 'a')
        except OSError as error:
            self.get_logger().warning(f'cannot check that {name} runs once ({error}); '
                                      'the graph check still warns')
            return None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            raise StartupError(f'{name} is already running in ROS_DOMAIN_ID {domain}: not '
                               'starting a second one (stop the other, or use another '
                               'namespace or domain)') from None
        return handle

    def _check_unique(self):
        # A namesake on another machine (discovery beyond localhost) holds no lock here.
        me = (self.get_name(), self.get_namespace())
        if self.get_node_names_and_namespaces().count(me) > 1:
            self.warnings.warn('duplicate', f'another {self.get_fully_qualified_name()} is in '
                               f'the graph of ROS_DOMAIN_ID {os.environ.get("ROS_DOMAIN_ID", 0)}'
                               ': each obeys the commands meant for the other; stop one')

    def create_timer(self, timer_period_sec, callback, callback_group=None, clock=None,
                     autostart=True):
        """Create a timer on steady time (a stopped ROS clock must not stop a watchdog)."""
        return super().create_timer(timer_period_sec, callback, callback_group,
                                    clock or STEADY_CLOCK, autostart)

    def report_command(self, command, accepted, reason='', **fields):
        """
        Answer a command on ``command_result`` (String, JSON), so that its sender knows.

        ``command`` is the topic it came on; the answer carries this node's name, whether it was
        accepted, the reason, how many of that command this node has received, and ``fields``.
        """
        count = self._command_counts[command] = self._command_counts.get(command, 0) + 1
        self._result_pub.publish(String(data=json.dumps(
            {'node': self.get_name(), 'command': command, 'accepted': bool(accepted),
             'reason': reason, 'count': count, **fields})))

    def poll_board(self, link, board):
        """Serve a serial link; warn of its faults; return the messages it brought."""
        messages, faults = link.poll()
        for kind, text in faults:
            self.warnings.warn(kind, f'{board}: {text}')
        return messages

    def publishers_of(self, topic):
        """Return the node (``/namespace/name``) of each publisher of ``topic`` in the graph."""
        return [f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                for info in self.get_publishers_info_by_topic(self.resolve_topic_name(topic))]

    # rclpy gives every publisher and subscription two QoS-event handlers by default; at 50 Hz
    # they cost a third of a node's CPU. All of this package's endpoints use the QoS above;
    # a mismatched outside subscriber still gets the warning from its own handlers.
    def create_subscription(self, *args, event_callbacks=None, **kwargs):
        """Create a subscription, without the default QoS-event handlers."""
        event_callbacks = event_callbacks or SubscriptionEventCallbacks(
            use_default_callbacks=False)
        return super().create_subscription(*args, event_callbacks=event_callbacks, **kwargs)

    def create_publisher(self, *args, event_callbacks=None, **kwargs):
        """Create a publisher, without the default QoS-event handlers."""
        event_callbacks = event_callbacks or PublisherEventCallbacks(use_default_callbacks=False)
        return super().create_publisher(*args, event_callbacks=event_callbacks, **kwargs)

    def _declare(self, cls, name, default, spec):
        override = self._parameter_overrides.get(name)
        if override is not None and override.type_ != Parameter.Type.NOT_SET:
            # Checked first, so a refusal reads as the offline simulator's does.
            try:
                cls.check_value(name, override.value)
            except SettingsError as error:
                raise StartupError(f'{self.get_name()}: {error} ({spec.describe()})') from None
            if isinstance(default, float) and override.type_ == Parameter.Type.INTEGER:
                # `max_depth: 10` in a parameter file is the double 10.0.
                self._parameter_overrides[name] = Parameter(
                    name, Parameter.Type.DOUBLE, float(override.value))
        descriptor = _descriptor(default, spec)
        value = list(default) if isinstance(default, tuple) else default
        empty = value == []
        if empty:
            # An empty list carries no type, and `[]` in a parameter file (as `ros2 param dump`
            # writes it) arrives as "not set": declare the type, then set the empty value,
            # so that get and dump show it and the dump loads back.
            value = Parameter.Type.DOUBLE_ARRAY
            descriptor.read_only = False  # refused at run time by _on_set_parameters instead
        try:
            parameter = self.declare_parameter(name, value, descriptor)
            if empty and parameter.value is None:
                self.set_parameters([Parameter(name, Parameter.Type.DOUBLE_ARRAY, [])])
        except (InvalidParameterValueException, InvalidParameterTypeException) as error:
            raise StartupError(f'{self.get_name()}: parameter {name} refused: {error}; it '
                               f'is: {spec.describe()}') from None
        got = self.get_parameter(name).value
        return default if got is None else (tuple(got) if isinstance(default, tuple) else got)

    def _doubles_stay_doubles(self, parameters):
        # `ros2 param set NODE move_weight 1` sends an integer; a double setting takes it as
        # 1.0, so the parameter keeps its type.
        return [Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                if p.type_ == Parameter.Type.INTEGER and p.name in self._owner
                and isinstance(self._owner[p.name].specs()[p.name][0], float) else p
                for p in parameters]

    def _refuse_unknown_overrides(self):
        known = set().union(*(cls.specs() for classes in NODE_SETTINGS.values()
                              for cls in classes)) | _ROS_PARAMETERS
        unknown = sorted(name for name in self._parameter_overrides
                         if name not in known and not name.startswith('qos_overrides.'))
        if unknown:
            raise StartupError(f'{self.get_name()}: unknown parameter(s) {", ".join(unknown)}')

    def _on_set_parameters(self, parameters):
        changes = {}
        for parameter in parameters:
            if parameter.name == USE_SIM_TIME:
                return SetParametersResult(
                    successful=False, reason=f'{USE_SIM_TIME} cannot change while running: the '
                    'winch runs on the system clock, and its watchdogs on steady time')
            cls = self._owner.get(parameter.name)
            if cls is not None:
                if not cls.specs()[parameter.name][1].runtime:
                    return SetParametersResult(
                        successful=False,
                        reason=f'{parameter.name} is read-only while the node runs')
                value = parameter.value
                if isinstance(cls.specs()[parameter.name][0], tuple):
                    value = tuple(value)
                changes.setdefault(cls, {})[parameter.name] = value
        try:
            new = {cls: self.settings[cls].replaced(**values) for cls, values in changes.items()}
            self.apply_settings(new)
        except SettingsError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.settings.update(new)
        for values in changes.values():
            for name, value in values.items():
                self.get_logger().info(f'{name} set to {value!r}')
        return SetParametersResult(successful=True)

    def apply_settings(self, changed):
        """
        Take new settings ``{cls: instance}`` while running; raise SettingsError to refuse.

        Only run-time settings can arrive here (the others are read-only).
        """

    def stop_safely(self):
        """Leave the hardware safe before the node goes away (the stepper stops the motor)."""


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
    for cls in NODE_SETTINGS[node_class.NAME]:
        for name, (default, spec) in cls.specs().items():
            lines.append(f'  {name} (default {default!r}): {spec.describe()}'
                         + ('' if spec.runtime else ' [read-only while running]'))
    return '\n'.join(lines)


def run(node_class, args=None):
    """
    Run one node until Ctrl-C or SIGTERM; return the exit status.

    rclpy's own signal handlers would shut the context down before the node could command a
    stop, so ours only note the signal and a timer raises KeyboardInterrupt in the spin; the
    node then calls :meth:`SettingsNode.stop_safely` while it can still publish.
    """
    argv = sys.argv if args is None else args
    extra = remove_ros_args(argv)[1:]
    if extra:
        wanted = set(extra) <= {'-h', '--help'}
        print(node_usage(node_class) if wanted else
              f'{node_class.NAME}: unknown argument(s) {" ".join(extra)} (parameters go after '
              '--ros-args; see --help)', file=sys.stdout if wanted else sys.stderr)
        return 0 if wanted else 2
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    status = 0
    try:
        node = node_class()
        # A signal's Python handler runs only when the executor's wait returns: this timer
        # bounds that wait and raises the stop, so Ctrl-C acts within 0.2 s on any node.
        node.create_timer(0.2, _check_stop)
        rclpy.spin(node)
    except StartupError as error:
        rclpy.logging.get_logger(node_class.NAME).fatal(str(error))
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                node.stop_safely()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    return status


def run_tool(make_node, body, args):
    """
    Run a command-line tool as a node: ``body(node)`` returns the exit status.

    Ctrl-C or SIGTERM ends it with status 130; the node and context are always cleaned up.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    node = make_node()
    node.create_timer(0.2, _check_stop, clock=STEADY_CLOCK)
    try:
        return body(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
