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

"""Throttled warnings: at most one per kind of trouble per period, the rest counted."""

import math

from .clock import now_seconds


class ThrottledWarnings:
    """
    Warn at most once per ``period`` seconds for each kind of trouble, counting the rest.

    rclpy's own throttle is per call site, so a NaN would hide a range error after it.

    Parameters
    ----------
    node : rclpy.node.Node
        Whose logger warns.
    period : float
        Shortest time between two warnings of one kind, s.

    """

    def __init__(self, node, period=2.0):
        self.node = node
        self.period = period
        self._last = {}
        self._hidden = {}

    def warn(self, kind, text):
        """Warn ``text`` unless a warning of ``kind`` was given less than a period ago."""
        now = now_seconds(self.node)
        if now - self._last.get(kind, -math.inf) < self.period:
            self._hidden[kind] = self._hidden.get(kind, 0) + 1
            return
        hidden = self._hidden.pop(kind, 0)
        self._last[kind] = now
        self.node.get_logger().warning(text + (f' ({hidden} more like it not shown)'
                                               if hidden else ''))
