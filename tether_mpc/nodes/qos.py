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

"""The QoS profiles of every topic of the stack: what each kind of message needs delivered."""

from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import qos_profile_sensor_data
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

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
