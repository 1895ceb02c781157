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
Step-pulse rate limiting and speed/pulse-rate conversion.

Sign conventions: a pulse rate is positive when paying cable out (payload going down); a
vertical speed follows REP-103 (positive up). The same limiter enforces the motor limits in
the ``stepper_pfm`` driver and models the physical motor inside the simulated plant.
"""

import math


def speed_to_pulse_rate(speed_up, depth_per_pulse):
    """Pulse rate (Hz, positive down) for a payload vertical speed (m/s, positive up)."""
    return -speed_up / depth_per_pulse


def pulse_rate_to_speed(pulse_rate, depth_per_pulse):
    """Payload vertical speed (m/s, positive up) for a pulse rate (Hz, positive down)."""
    return -pulse_rate * depth_per_pulse


class PulseLimiter:
    """
    Keeps a pulse rate inside the motor's rate and acceleration limits.

    Parameters
    ----------
    limits : WinchLimits
        ``max_pulse_rate`` (Hz) and ``max_pulse_accel`` (Hz/s).

    """

    def __init__(self, limits):
        self.limits = limits
        self.rate = 0.0

    def step(self, commanded_rate, dt):
        """
        Move the applied rate toward ``commanded_rate`` over ``dt`` seconds; return it (Hz).

        A non-finite command is treated as a command to stop.
        """
        if not math.isfinite(commanded_rate):
            commanded_rate = 0.0
        limit = self.limits.max_pulse_rate
        target = min(max(commanded_rate, -limit), limit)
        max_change = self.limits.max_pulse_accel * max(dt, 0.0)
        change = min(max(target - self.rate, -max_change), max_change)
        self.rate = min(max(self.rate + change, -limit), limit)
        return self.rate

    def stop(self):
        """Stop at once (emergency stop, watchdog); return the applied rate, 0 Hz."""
        self.rate = 0.0
        return self.rate
