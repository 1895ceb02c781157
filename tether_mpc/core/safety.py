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
The winch's safety layer: the last word on every pulse rate before it reaches the motor.

:class:`SafetyGuard` holds whatever the controller asks against what is known of the payload,
in this order: an operator stop (latched until released), a stall or slack (pulses sent
while the depth does not follow; latched), a move that overran its plan (latched), a depth
reading that is missing or stale (until it returns), and the depth envelope (no reeling in
above ``surface_margin``, no paying out below ``max_depth``). Latched stops are released by
the operator; the others end by themselves when the cause is gone.
"""

from dataclasses import dataclass

from .settings import setting
from .settings import Settings

OPERATOR = 'operator stop'
STALL = 'stall or slack'
OVERRUN = 'move overran'
NO_DEPTH = 'no depth'
SURFACE = 'at the surface margin'
BOTTOM = 'at the maximum depth'
LATCHED = (OPERATOR, STALL, OVERRUN)


@dataclass(frozen=True)
class SafetySettings(Settings):
    """Limits the safety layer holds the motor to."""

    depth_timeout: float = setting(
        0.5, 's', 'No depth for this long stops the motor until depth returns', low=0.01,
        high=60.0, runtime=True)
    stall_time: float = setting(
        2.0, 's', 'Window over which depth must follow the pulses sent', low=0.1, high=60.0,
        runtime=True)
    stall_travel: float = setting(
        0.1, 'm', 'Expected travel in the window above which a stall can be judged', low=0.001,
        high=100.0, runtime=True)
    stall_fraction: float = setting(
        0.3, '', 'Depth moving less than this share of the expected travel is a stall or slack',
        low=0.0, high=1.0, runtime=True)
    overrun_tolerance: float = setting(
        0.2, 'm', 'Distance from the target that counts as not yet arrived', low=0.001,
        high=100.0, runtime=True)
    overrun_time: float = setting(
        10.0, 's', 'Not arrived this long after the planned end of a move stops the motor',
        low=0.1, high=3600.0, runtime=True)


class SafetyGuard:
    """
    Limits commanded pulse rates to what is safe.

    Parameters
    ----------
    settings : SafetySettings
    envelope : DepthEnvelope
        ``surface_margin`` and ``max_depth``.
    depth_per_pulse : float
        Nominal payload travel per pulse, m (for the stall check).

    """

    def __init__(self, settings, envelope, depth_per_pulse):
        self.settings = settings
        self.envelope = envelope
        self.depth_per_pulse = float(depth_per_pulse)
        self.latched = None
        self._depth = None          # (time, depth) of the last reading
        self._window = []           # (time, depth, pulses sent so far)
        self._pulses = 0.0
        self._target = None         # (target depth, planned arrival time)

    def operator_stop(self, stop):
        """Latch (True) or release (False) the operator stop; release clears every latch."""
        self.latched = OPERATOR if stop else None
        self._window.clear()

    def depth(self, now, depth):
        """Take a depth reading (m) at ``now`` (s)."""
        self._depth = (now, float(depth))
        self._window.append((now, float(depth), self._pulses))
        while self._window and now - self._window[0][0] > self.settings.stall_time:
            self._window.pop(0)

    def plan(self, target_depth, arrival_time):
        """Take the current move's target (m) and planned arrival (s); None: no move."""
        self._target = None if target_depth is None else (float(target_depth),
                                                          float(arrival_time))

    def applied(self, rate, dt):
        """Account ``rate`` (Hz, signed) applied for ``dt`` s (for the stall check)."""
        self._pulses += rate * dt

    def limit(self, now, rate):
        """
        Return ``(allowed_rate, reason)`` for a commanded ``rate`` (Hz, positive down).

        ``reason`` is None when the command passes unchanged.
        """
        s = self.settings
        if self.latched is None:
            self.latched = self._stalled() or self._overran(now)
        if self.latched:
            return 0.0, self.latched
        if self._depth is None or now - self._depth[0] > s.depth_timeout:
            return 0.0, NO_DEPTH
        depth = self._depth[1]
        if rate < 0.0 and depth <= self.envelope.surface_margin:
            return 0.0, SURFACE
        if rate > 0.0 and depth >= self.envelope.max_depth:
            return 0.0, BOTTOM
        return rate, None

    def _stalled(self):
        s = self.settings
        if len(self._window) < 2 or self._window[-1][0] - self._window[0][0] < 0.9 * s.stall_time:
            return None
        # Net travel, signed: a reversal inside the window is not mistaken for a stall.
        expected = (self._window[-1][2] - self._window[0][2]) * self.depth_per_pulse
        moved = self._window[-1][1] - self._window[0][1]
        if abs(expected) >= s.stall_travel and moved * (1.0 if expected > 0 else -1.0) < (
                s.stall_fraction * abs(expected)):
            return STALL
        return None

    def _overran(self, now):
        if self._target is None or self._depth is None:
            return None
        target, arrival = self._target
        late = now - arrival > self.settings.overrun_time
        if late and abs(self._depth[1] - target) > self.settings.overrun_tolerance:
            return OVERRUN
        return None
