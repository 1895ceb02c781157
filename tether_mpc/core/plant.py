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
Simulated winch, tether and water: what the controller drives when there is no hardware.

Pulses pay cable out through the depth-per-pulse gain (which may differ from the controller's
model), optionally through a first-order lag, limited like the real motor. A cross-current
holds the tether at an angle off vertical, so depth = payout * cos(angle). Displacement events
pull the payload up by an offset for a while, then let go. The depth sensor adds white noise.
The payload never rises above the surface. Seeded, so a run repeats exactly.
"""

from dataclasses import dataclass
import math

import numpy as np

from .settings import setting
from .settings import Settings
from .settings import SettingsError
from .stepper import PulseLimiter


@dataclass(frozen=True)
class PlantSettings(Settings):
    """The simulated winch and water."""

    gain: float = setting(0.5e-3, 'm/pulse', 'True cable payout per step pulse', low=1.0e-7,
                          high=0.1)
    lag: float = setting(0.0, 's', 'First-order lag from pulse rate to payout speed', low=0.0,
                         high=10.0)
    noise_std: float = setting(0.005, 'm', 'White noise on the measured depth', low=0.0,
                               high=1.0)
    cable_angle_deg: float = setting(
        0.0, 'deg', 'Angle a cross-current holds the tether off vertical', low=0.0, high=80.0)
    displacement_times: tuple = setting(
        (), 's', 'Start times of sudden displacements of the payload, after the cast starts',
        low=0.0)
    displacement_offsets: tuple = setting(
        (), 'm', 'How far each displacement pulls the payload up', low=-100.0, high=100.0)
    displacement_durations: tuple = setting(
        (), 's', 'How long each displacement lasts before release', low=0.0)
    initial_depth: float = setting(0.0, 'm', 'Payload depth (and cable out) at the start',
                                   low=0.0, high=11000.0)
    seed: int = setting(1, '', 'Seed of the sensor noise', low=0, high=2 ** 31 - 1)

    def check(self):
        counts = {len(self.displacement_times), len(self.displacement_offsets),
                  len(self.displacement_durations)}
        if len(counts) != 1:
            raise SettingsError(
                'displacement_times, displacement_offsets and displacement_durations must have '
                f'the same length, got {len(self.displacement_times)}, '
                f'{len(self.displacement_offsets)} and {len(self.displacement_durations)}')


class WinchPlant:
    """
    The simulated plant, advanced by the time passed at each :meth:`step`.

    Parameters
    ----------
    settings : PlantSettings
    limits : WinchLimits
        The physical motor's rate and acceleration limits.
    period : float
        Nominal length of one step, s (the sampling period of whoever drives it).

    """

    def __init__(self, settings, limits, period):
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'period must be a positive number of seconds, got {period!r}')
        self.settings = settings
        self.period = float(period)
        self.motor = PulseLimiter(limits)
        self._rng = np.random.default_rng(settings.seed)
        self._cos = math.cos(math.radians(settings.cable_angle_deg))
        self._events = list(zip(settings.displacement_times, settings.displacement_offsets,
                                settings.displacement_durations))
        self.time = 0.0
        # Plant time the displacement times count from: the cast's start (0 offline; the
        # running stack sets it when the cast begins).
        self.event_origin = 0.0
        self.cable_out = settings.initial_depth / self._cos
        self._speed_rate = 0.0  # pulse rate the payout actually follows, after the lag, Hz
        self.pulses = 0.0
        self.held = False  # the payload caught fast: the drum turns, the payload stays
        self.measured_depth = self.measure()

    @property
    def applied_rate(self):
        """Return the pulse rate the motor ran at over the last step, Hz."""
        return self.motor.rate

    @property
    def depth(self):
        """Return the true payload depth now, m (never above the surface)."""
        t = self.time - self.event_origin
        offset = sum(o for start, o, length in self._events if start <= t < start + length)
        return max(0.0, self.cable_out * self._cos - offset)

    def measure(self):
        """Return a depth sensor reading now, m: the true depth plus white noise."""
        noise = self.settings.noise_std
        return self.depth + (self._rng.normal(0.0, noise) if noise > 0.0 else 0.0)

    def step(self, pulse_rate, dt):
        """
        Run the motor at ``pulse_rate`` (Hz, positive down) for ``dt`` seconds.

        Parameters
        ----------
        pulse_rate : float
            Commanded pulse rate, Hz; the motor's limits apply.
        dt : float
            Time passed, s. A plant on a wall-clock timer passes the time that really passed,
            so a late tick loses no travel.

        Returns
        -------
        float
            The depth measured at the end of the period, m.

        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be a positive number of seconds, got {dt!r}')
        rate = self.motor.step(pulse_rate, dt)
        lag = self.settings.lag
        if lag > 0.0:
            decay = math.exp(-dt / lag)
            travel = rate * dt + (self._speed_rate - rate) * lag * (1.0 - decay)
            self._speed_rate = rate + (self._speed_rate - rate) * decay
        else:
            travel = rate * dt
            self._speed_rate = rate
        self.pulses += abs(rate) * dt
        # The drum cannot reel in past the surface stop.
        if not self.held:
            self.cable_out = max(0.0, self.cable_out + self.settings.gain * travel)
        self.time += dt
        self.measured_depth = self.measure()
        return self.measured_depth
