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
SettingsNode: a node whose ROS parameters are declared from the core's settings classes.

Each tunable is declared from its :class:`~tether_mpc.core.settings.Spec`: the description
carries the unit and range, the range is also a ROS range, and settings that are unsafe to
change while running are read-only (so are ``use_sim_time``, always false, and rclpy's own
start-up parameters): ``ros2 param describe`` says ``Read only: true`` for every parameter the
node refuses to change. Setting a parameter to the value it has is never refused, so that
``ros2 param load`` of a node's own dump succeeds. A value the settings refuse (at start or by
a parameter update) is refused with the settings' own message; at start the node then exits
with status 2.
Which classes a node declares is ``NODE_SETTINGS[NAME]`` of :mod:`tether_mpc.core.node_settings`,
named in each node's class as ``SETTINGS``.
"""

import array
import fcntl
import json
import math
import os
import tempfile

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.exceptions import InvalidParameterValueException
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from .clock import STEADY_CLOCK
from .qos import RESULT_QOS
from .throttle import ThrottledWarnings
from ..core.messages import command_result
from ..core.node_settings import NODE_SETTINGS
from ..core.settings import SettingsError
from ..io.params import node_parameters
from ..io.params import read_parameter_file

# Parameters every rclpy node declares by itself.
USE_SIM_TIME = 'use_sim_time'
USE_SIM_TIME_REFUSED = (f'{USE_SIM_TIME} cannot change while running: the winch runs on the '
                        'system clock, and its watchdogs on steady time')
_ROS_PARAMETERS = {USE_SIM_TIME, 'start_type_description_service'}
# Where nodes hold the lock on their name (per domain), and how often they look for a
# namesake in the graph.
NAME_LOCK_DIR = os.path.join(tempfile.gettempdir(), 'tether_mpc-nodes')
UNIQUE_CHECK_PERIOD = 1.0  # s
# Every parameter name any node of the package declares (a shared parameter file holds them).
KNOWN_PARAMETERS = set().union(*(cls.specs() for classes in NODE_SETTINGS.values()
                                 for cls in classes)) | _ROS_PARAMETERS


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


_ARRAYS = {Parameter.Type.BYTE_ARRAY, Parameter.Type.BOOL_ARRAY, Parameter.Type.INTEGER_ARRAY,
           Parameter.Type.DOUBLE_ARRAY, Parameter.Type.STRING_ARRAY}


def _same_value(a, b):
    # Parameter values: arrays (lists, tuples, array.array) element by element, NaN equal to NaN.
    if isinstance(a, (list, tuple, array.array)) and isinstance(b, (list, tuple, array.array)):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def given_parameter_names(node_name, cli_args=None, parameter_overrides=None):
    """
    Return the names of the parameters a node is given: ``-p``, ``--params-file``, overrides.

    Parameters
    ----------
    node_name : str
        The node's name; a parameter file's ``/**`` section and the node's own count.
    cli_args : list of str, optional
        The node's command-line arguments (``--ros-args ... [--]`` sections are read).
    parameter_overrides : list of rclpy.parameter.Parameter, optional
        Overrides given to the node's constructor.

    Raises
    ------
    SettingsError
        For a parameter file that cannot be read.

    """
    names = {parameter.name for parameter in parameter_overrides or ()}
    ros = False
    words = list(cli_args or ())
    for index, word in enumerate(words):
        if word == '--ros-args':
            ros = True
        elif word == '--':
            ros = False
        elif ros and index + 1 < len(words):
            value = words[index + 1]
            if word in ('-p', '--param'):
                names.add(value.partition(':=')[0])
            elif word == '--params-file':
                names.update(node_parameters(read_parameter_file(value), node_name))
    return names


class SettingsNode(Node):
    """
    A node whose parameters are the settings classes ``SETTINGS`` declare.

    ``self.settings[cls]`` holds the current, validated settings. Subclasses set ``NAME`` and
    ``SETTINGS = NODE_SETTINGS[NAME]``, and override :meth:`apply_settings` to take run-time
    changes. The keyword arguments are those of :class:`rclpy.node.Node` but the name
    (``context``, ``namespace``, ``cli_args``, ``parameter_overrides``, ...); unknown
    parameters are refused among those given by ``cli_args`` and ``parameter_overrides``
    (the run loop passes the process's ROS arguments as ``cli_args``).
    """

    NAME = ''
    SETTINGS = ()

    def __init__(self, **node_options):
        given = given_parameter_names(self.NAME, node_options.get('cli_args'),
                                      node_options.get('parameter_overrides'))
        # The type description service only serves tools that discover types at run time;
        # every entity a node has costs CPU on each wake-up of the executor.
        node_options['parameter_overrides'] = [
            *(node_options.get('parameter_overrides') or ()),
            Parameter('start_type_description_service', value=False)]
        super().__init__(self.NAME, **node_options)
        self._name_lock = self._claim_name()  # before anything else can act
        self.settings = {}
        self._owner = {}
        for cls in self.SETTINGS:
            values = {}
            for name, (default, spec) in cls.specs().items():
                values[name] = self._declare(cls, name, default, spec)
                self._owner[name] = cls
            try:
                self.settings[cls] = cls.from_mapping(values)
            except SettingsError as error:
                raise StartupError(f'{self.get_name()}: {error}') from None
        unknown = sorted(name for name in given
                         if name not in KNOWN_PARAMETERS and not name.startswith('qos_overrides.'))
        if unknown:
            raise StartupError(f'{self.get_name()}: unknown parameter(s) {", ".join(unknown)}')
        if self.get_parameter(USE_SIM_TIME).value:
            raise StartupError(f'{self.get_name()}: {USE_SIM_TIME} is not supported: the winch '
                               'runs on the system clock')
        self.set_descriptor(USE_SIM_TIME, ParameterDescriptor(
            type=Parameter.Type.BOOL.value, read_only=True,
            description='Always false: the winch runs on the system clock (refused at start and '
            'while running)'))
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
            command_result(self.get_name(), command, accepted, reason, count, **fields))))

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

    def _given_value(self, name):
        # What the node was given for `name` (None if nothing): declared untyped, so that any
        # value arrives and the settings refuse it in their own words, then undeclared to be
        # declared again with its type, range and description.
        given = self.declare_parameter(
            name, None, ParameterDescriptor(dynamic_typing=True)).value
        self.undeclare_parameter(name)
        return given

    def _declare(self, cls, name, default, spec):
        given = self._given_value(name)
        if given is not None:
            # Checked first, so a refusal reads as the offline simulator's does.
            try:
                cls.check_value(name, given)
            except SettingsError as error:
                raise StartupError(f'{self.get_name()}: {error} ({spec.describe()})') from None
            if isinstance(default, float) and type(given) is int:
                given = float(given)  # `max_depth: 10` in a parameter file is the double 10.0
        descriptor = _descriptor(default, spec)
        value = given if given is not None else (
            list(default) if isinstance(default, tuple) else default)
        expected = Parameter.Type.DOUBLE_ARRAY if isinstance(default, tuple) else (
            Parameter.Type.from_parameter_value(default))
        if default == ():
            descriptor.read_only = False  # set once declared, then made read-only (below)
        try:
            if isinstance(default, tuple) and len(value) == 0:
                # An empty list carries no type, and `[]` in a parameter file (as `ros2 param
                # dump` writes it) arrives as "not set": declare the type, then set the empty
                # value, so that get and dump show it and the dump loads back.
                self.declare_parameter(name, expected, descriptor, ignore_override=True)
                self.set_parameters([Parameter(name, Parameter.Type.DOUBLE_ARRAY, [])])
            else:
                actual = Parameter.Type.from_parameter_value(value)
                if actual != expected:
                    raise InvalidParameterTypeException(Parameter(name, actual, value),
                                                        expected.name)
                self.declare_parameter(name, value, descriptor, ignore_override=True)
        except (InvalidParameterValueException, InvalidParameterTypeException) as error:
            raise StartupError(f'{self.get_name()}: parameter {name} refused: {error}; it '
                               f'is: {spec.describe()}') from None
        if not spec.runtime and not self.describe_parameter(name).read_only:
            # The empty list is set: from now on the parameter says what it is, read-only.
            final = _descriptor(default, spec)
            final.type = self.describe_parameter(name).type
            self.set_descriptor(name, final)
        got = self.get_parameter(name).value
        return default if got is None else (tuple(got) if isinstance(default, tuple) else got)

    def set_parameters(self, parameter_list):
        """Set each parameter on its own, as rclpy does (see :meth:`set_parameters_atomically`)."""
        return [self.set_parameters_atomically([parameter]) for parameter in parameter_list]

    def set_parameters_atomically(self, parameter_list):
        """
        Set the parameters all at once, as rclpy does; the value a parameter has is always taken.

        A parameter given the value (and type) it already has changes nothing and is never
        refused, read-only or not (``use_sim_time`` false, a read-only setting's own value: a
        node's own ``ros2 param dump`` loads back). A read-only one given another value is
        refused saying so; the others go to rclpy, and so to the settings.

        Raises
        ------
        rclpy.exceptions.ParameterNotDeclaredException
            For a parameter the node does not have, as rclpy raises it.

        """
        changed = [parameter for parameter in self._doubles_stay_doubles(parameter_list)
                   if not self._has_value(parameter)]
        if not changed:
            return SetParametersResult(successful=True)
        for parameter in changed:
            if self.has_parameter(parameter.name) and (
                    self.describe_parameter(parameter.name).read_only):
                return SetParametersResult(successful=False,
                                           reason=self._read_only_reason(parameter.name))
        return super().set_parameters_atomically(changed)

    def _has_value(self, parameter):
        # True if `parameter` holds the type and value the node's parameter of that name has.
        if not self.has_parameter(parameter.name):
            return False
        try:
            current = self.get_parameter(parameter.name)
        except ParameterUninitializedException:  # declared with a type only, no value yet
            return False
        if current.type_ in _ARRAYS and parameter.type_ in _ARRAYS and not len(
                current.value) and not len(parameter.value):
            return True  # `[]` carries no type: ros2 param load sends a dumped `[]` as bools
        return current.type_ == parameter.type_ and _same_value(current.value, parameter.value)

    def _read_only_reason(self, name):
        if name == USE_SIM_TIME:
            return USE_SIM_TIME_REFUSED
        if name in self._owner:
            return (f'{name} is read-only while the node runs: set it in the parameter file '
                    'and restart the node')
        return f'{name} is read-only: it is set when the node starts'

    def _doubles_stay_doubles(self, parameters):
        # `ros2 param set NODE move_weight 1` sends an integer; a double setting takes it as
        # 1.0, so the parameter keeps its type.
        return [Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                if p.type_ == Parameter.Type.INTEGER and p.name in self._owner
                and isinstance(self._owner[p.name].specs()[p.name][0], float) else p
                for p in parameters]

    def _on_set_parameters(self, parameters):
        changes = {}
        for parameter in parameters:
            if parameter.name == USE_SIM_TIME:  # read-only: refused before, kept as a guard
                return SetParametersResult(successful=False, reason=USE_SIM_TIME_REFUSED)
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
