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
import math
import re
import signal

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rclpy.qos import qos_profile_sensor_data
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import MultiArrayDimension

from ..core.settings import SettingsError
from ..params import NODE_SETTINGS

# Sensor streams: newest wins, a lost sample is replaced by the next one.
SENSOR_QOS = qos_profile_sensor_data
# Commands and setpoints: every one delivered, in order.
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# State that a late subscriber must still get (the cast state, the controller status).
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def deep(qos, depth=200):
    """Return ``qos`` with a deep queue, for listeners that must not drop samples when busy."""
    return QoSProfile(history=qos.history, depth=max(qos.depth, depth),
                      reliability=qos.reliability, durability=qos.durability)


# Parameters every rclpy node declares by itself.
_ROS_PARAMETERS = {'use_sim_time', 'start_type_description_service'}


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
    if isinstance(default, float):
        # A whole number in a parameter file (`max_depth: 10`) is a float setting too;
        # the settings check the type and the range.
        descriptor.dynamic_typing = True
    return descriptor


def now_seconds(node):
    """Return the node's clock (ROS time) in seconds."""
    return node.get_clock().now().nanoseconds * 1e-9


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
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.warnings = ThrottledWarnings(self)

    def poll_board(self, link, board):
        """Serve a serial link; warn of its faults; return the messages it brought."""
        messages, faults = link.poll()
        for kind, text in faults:
            self.warnings.warn(kind, f'{board}: {text}')
        return messages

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
        if override is not None:
            # Checked first, so a refusal reads as the offline simulator's does.
            try:
                cls.check_value(name, override.value)
            except SettingsError as error:
                raise StartupError(f'{self.get_name()}: {error} ({spec.describe()})') from None
        descriptor = _descriptor(default, spec)
        value = list(default) if isinstance(default, tuple) else default
        if value == []:
            value = Parameter.Type.DOUBLE_ARRAY  # an empty default carries no type
        try:
            parameter = self.declare_parameter(name, value, descriptor)
        except (InvalidParameterValueException, InvalidParameterTypeException) as error:
            raise StartupError(f'{self.get_name()}: parameter {name} refused: {error}; it '
                               f'is: {spec.describe()}') from None
        got = parameter.value
        return default if got is None else (tuple(got) if isinstance(default, tuple) else got)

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
            cls = self._owner.get(parameter.name)
            if cls is not None:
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


def run(node_class, args=None):
    """
    Run one node until Ctrl-C or SIGTERM; return the exit status.

    rclpy's own signal handlers would shut the context down before the node could command a
    stop, so ours only note the signal and a timer raises KeyboardInterrupt in the spin; the
    node then calls :meth:`SettingsNode.stop_safely` while it can still publish.
    """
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
    try:
        return body(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
