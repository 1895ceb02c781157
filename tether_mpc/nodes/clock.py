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

"""Steady time, the one clock of every watchdog, timer, plan and stop of the nodes."""

import time

from rclpy.clock import Clock
from rclpy.clock import ClockType

# Every node's timers run on this clock.
STEADY_CLOCK = Clock(clock_type=ClockType.STEADY_TIME)


def now_seconds(node=None):
    """
    Return steady time in seconds (CLOCK_MONOTONIC: one clock for every process on the buoy).

    Every watchdog, timer, plan and stop runs on it, never on the ROS clock: a client can stop
    the ROS clock (``use_sim_time`` with no ``/clock``), but not this one. Message stamps and
    recorded times stay on the ROS clock.
    """
    return time.monotonic()
