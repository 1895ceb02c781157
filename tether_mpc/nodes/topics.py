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

"""The stack's topics, their message types and QoS, in one place (recorder, player, report)."""

from .qos import COMMAND_QOS
from .qos import LATCHED_QOS
from .qos import RESULT_QOS
from .qos import SENSOR_QOS

# Relative topic name: (message type, QoS profile).
STACK_TOPICS = {
    'pressure': ('sensor_msgs/msg/FluidPressure', SENSOR_QOS),
    'depth': ('std_msgs/msg/Float64', SENSOR_QOS),
    'sim/true_depth': ('std_msgs/msg/Float64', SENSOR_QOS),
    'buoy/imu': ('sensor_msgs/msg/Imu', SENSOR_QOS),
    'depth_setpoint': ('std_msgs/msg/Float64', COMMAND_QOS),
    'depth_setpoint_preview': ('std_msgs/msg/Float64MultiArray', COMMAND_QOS),
    'cast_state': ('std_msgs/msg/String', LATCHED_QOS),
    'controller_status': ('std_msgs/msg/String', LATCHED_QOS),
    'winch/cmd_vel': ('geometry_msgs/msg/Twist', COMMAND_QOS),
    'winch/pulse_rate': ('std_msgs/msg/Float64', SENSOR_QOS),
    'winch/cable_out': ('std_msgs/msg/Float64', SENSOR_QOS),
    'winch/safety': ('std_msgs/msg/String', LATCHED_QOS),
    'winch/stop': ('std_msgs/msg/Bool', COMMAND_QOS),
    'depth_command': ('std_msgs/msg/Float64', COMMAND_QOS),
    'cast_plan': ('std_msgs/msg/String', COMMAND_QOS),
    'tare': ('std_msgs/msg/Empty', COMMAND_QOS),
    'command_result': ('std_msgs/msg/String', RESULT_QOS),
    'hold_event': ('std_msgs/msg/String', RESULT_QOS),
    'mission': ('std_msgs/msg/String', COMMAND_QOS),
    'mission_stop': ('std_msgs/msg/Empty', COMMAND_QOS),
    'mission_state': ('std_msgs/msg/String', LATCHED_QOS),
}


def message_class(type_name):
    """Return the Python class of ``pkg/msg/Name``; raise ValueError if it cannot be loaded."""
    import importlib
    try:
        package, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise ValueError(f'message type {type_name!r} is not available here') from None
