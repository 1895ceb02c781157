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
model), optionally through a first-order lag and the worm gear's backlash, limited like the
real motor; on a layered drum the payout per pulse falls as layers empty. A cross-current
holds the tether at an angle off vertical (optionally growing with cable out), so depth =
payout * cos(angle). Displacement events pull the payload up by an offset for a while, then let
go. The depth sensor reads the true depth of a moment ago (its conversion time), adds white
noise and quantises. The payload never rises above the surface. Seeded, so a run repeats
exactly. Every effect beyond gain, noise, constant angle and displacements is off by default.

With a sea state (:class:`~tether_mpc.core.sea.SeaSettings`) the buoy heaves by ``z`` (m, up):
the payload's true depth below the mean sea surface is the cable geometry's depth minus the
heave, and the sensor reads the pressure head of linear wave theory there, the depth plus the
wave's dynamic head (:mod:`tether_mpc.core.sea`). A payload held fast stays where it was caught
while the buoy heaves above it.
"""

from collections import deque
from dataclasses import dataclass
import math

import numpy as np

from .drum import Drum
from .sea import Sea
from .settings import setting
from .settings import Settings
from .settings import SettingsError
from .stepper import PulseLimiter


# The steepest the tether may lean, deg: the range of cable_angle_deg and where the angle that
# grows with cable out stops.
MAX_CABLE_ANGLE = 80.0
# Most cable the winch may carry, m (above the deepest ocean at the steepest angle).
MAX_CABLE_LENGTH = 1.0e5


def cable_angle(settings, cable_out):
    """
    Return the tether's angle off vertical with ``cable_out`` m paid out, deg.

    ``cable_angle_deg + cable_angle_deg_per_m * cable_out``, clipped to 0 .. 80 deg.
    """
    angle = settings.cable_angle_deg + settings.cable_angle_deg_per_m * cable_out
    return min(max(angle, 0.0), MAX_CABLE_ANGLE)


def initial_cable_out(settings):
    """
    Return the cable out at the start, m: what holds the payload at ``initial_depth``.

    With an angle that changes with cable out, the cable out whose depth
    ``cable_out * cos(angle(cable_out))`` is ``initial_depth``, found by bisection.
    """
    depth = settings.initial_depth
    if settings.cable_angle_deg_per_m == 0.0:
        return depth / math.cos(math.radians(settings.cable_angle_deg))
    if depth == 0.0:
        return 0.0

    def depth_at(cable_out):
        return cable_out * math.cos(math.radians(cable_angle(settings, cable_out)))

    # cos(angle) lies in cos(80 deg) .. 1, so the cable out lies in depth .. depth / cos(80 deg)
    # (a bracket even where depth falls as cable goes out, with a steep angle gradient).
    low, high = depth, depth / math.cos(math.radians(MAX_CABLE_ANGLE))
    for _ in range(200):
        middle = 0.5 * (low + high)
        if middle in (low, high):
            break
        if depth_at(middle) < depth:
            low = middle
        else:
            high = middle
    return high


@dataclass(frozen=True)
class PlantSettings(Settings):
    """The simulated winch and water."""

    gain: float = setting(0.5e-3, 'm/pulse', 'True cable payout per step pulse (at the start, '
                          'with drum layers on)', low=1.0e-7, high=0.1)
    lag: float = setting(0.0, 's', 'First-order lag from pulse rate to payout speed', low=0.0,
                         high=10.0)
    noise_std: float = setting(0.005, 'm', 'White noise on the measured depth', low=0.0,
                               high=1.0)
    cable_angle_deg: float = setting(
        0.0, 'deg', 'Angle a cross-current holds the tether off vertical', low=0.0,
        high=MAX_CABLE_ANGLE)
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
    drum_core_diameter: float = setting(
        0.0, 'm', 'Diameter of the bare drum under the cable layers; 0: no layers, the payout '
        'per pulse is gain throughout', low=0.0, high=10.0)
    drum_cable_diameter: float = setting(
        0.004, 'm', 'Diameter of the cable wound on the drum (with drum layers on)',
        low=1.0e-4, high=0.1)
    drum_width: float = setting(
        0.1, 'm', 'Width of the drum between its flanges (with drum layers on)', low=1.0e-3,
        high=10.0)
    cable_length: float = setting(
        MAX_CABLE_LENGTH, 'm', 'Total cable on the winch: cable out stops there', low=0.01,
        high=MAX_CABLE_LENGTH)
    backlash_pulses: float = setting(
        0.0, 'pulses', 'Worm-gear backlash: after the motor reverses, this many pulses turn '
        'the worm without moving the drum', low=0.0, high=100000.0)
    sensor_delay: float = setting(
        0.0, 's', 'The depth reading is of the true depth this long ago (sensor conversion '
        'and read-out)', low=0.0, high=1.0)
    sensor_resolution: float = setting(
        0.0, 'm', 'Readings are multiples of this, after the noise; 0: not quantised',
        low=0.0, high=0.1)
    cable_angle_deg_per_m: float = setting(
        0.0, 'deg/m', 'Change of the tether angle with cable out (a current varying with '
        'depth); the angle stays within 0 .. 80 deg', low=-MAX_CABLE_ANGLE,
        high=MAX_CABLE_ANGLE)

    def check(self):
        counts = {len(self.displacement_times), len(self.displacement_offsets),
                  len(self.displacement_durations)}
        if len(counts) != 1:
            raise SettingsError(
                'displacement_times, displacement_offsets and displacement_durations must have '
                f'the same length, got {len(self.displacement_times)}, '
                f'{len(self.displacement_offsets)} and {len(self.displacement_durations)}')
        cable_out = initial_cable_out(self)
        if not cable_out < self.cable_length:
            raise SettingsError(
                f'cable_length ({self.cable_length:g} m) must exceed the cable out at the start '
                f'({cable_out:.6g} m, for initial_depth {self.initial_depth:g} m at the cable '
                'angle)')

    @property
    def drum(self):
        """Return the layered :class:`~tether_mpc.core.drum.Drum`, or None when it is off."""
        if self.drum_core_diameter == 0.0:
            return None
        return Drum(self.drum_core_diameter, self.drum_cable_diameter, self.drum_width,
                    self.cable_length)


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
    sea : SeaSettings, optional
        The swell that heaves the buoy; none (calm water) by default.

    """

    def __init__(self, settings, limits, period, sea=None):
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'period must be a positive number of seconds, got {period!r}')
        self.settings = settings
        self.period = float(period)
        # None in calm water: every depth is then computed exactly as without a sea.
        self.sea = Sea(sea) if sea is not None and sea.wave_height > 0.0 else None
        self._held = False
        self._held_depth = 0.0
        # The swell's clock runs this far ahead of the plant's, s (the offline simulator
        # starts the sea with the IMU, before the cast).
        self.sea_time_offset = 0.0
        self.motor = PulseLimiter(limits)
        self._rng = np.random.default_rng(settings.seed)
        self._cos = math.cos(math.radians(settings.cable_angle_deg))
        self._events = list(zip(settings.displacement_times, settings.displacement_offsets,
                                settings.displacement_durations))
        self.time = 0.0
        # Plant time the displacement times count from: the cast's start (0 offline; the
        # running stack sets it when the cast begins).
        self.event_origin = 0.0
        self.cable_out = initial_cable_out(settings)
        self._drum = settings.drum
        self._start_radius = self._drum.radius(self.cable_out) if self._drum else None
        self._speed_rate = 0.0  # pulse rate the payout actually follows, after the lag, Hz
        # Where the worm sits in the gear's play, pulses: 0 engaged paying out (the payload's
        # weight holds the wheel on that flank at the start), backlash_pulses engaged reeling in.
        self._play = 0.0
        self.pulses = 0.0
        # (time s, pressure head m) of the last sensor_delay, for the delayed reading.
        self._history = deque([(self.time, self._head())])
        self.measured_depth = self.measure()

    @property
    def held(self):
        """Return whether the payload is caught fast: the drum turns, the payload stays."""
        return self._held

    @held.setter
    def held(self, held):
        if held and not self._held:
            self._held_depth = self.depth  # in a swell it stays there as the buoy heaves
        self._held = bool(held)

    @property
    def heave(self):
        """Return the buoy's heave now, m, positive up (0 in calm water)."""
        return 0.0 if self.sea is None else self.sea.heave(self.sea_time)

    @property
    def sea_time(self):
        """Return the swell's time now, s: the plant's plus ``sea_time_offset``."""
        return self.time + self.sea_time_offset

    @property
    def applied_rate(self):
        """Return the pulse rate the motor ran at over the last step, Hz."""
        return self.motor.rate

    @property
    def cable_angle_deg(self):
        """Return the tether's angle off vertical now, deg."""
        if self.settings.cable_angle_deg_per_m == 0.0:
            return self.settings.cable_angle_deg
        return cable_angle(self.settings, self.cable_out)

    @property
    def payout_per_pulse(self):
        """Return the cable paid out per drum-moving pulse now, m (falls as layers empty)."""
        if self._drum is None:
            return self.settings.gain
        return self.settings.gain * (self._drum.radius(self.cable_out) / self._start_radius)

    @property
    def depth(self):
        """
        Return the true payload depth now, m, below the mean sea surface.

        Never above the surface: in calm water never above 0; in a swell, never above the
        buoy (cable geometry depth 0 less the heave).
        """
        if self.sea is None:
            return self._geometry_depth()
        if self._held:
            return self._held_depth
        return self._geometry_depth() - self.heave

    def _geometry_depth(self):
        """Return the depth of the payload below the buoy along the vertical, m."""
        t = self.time - self.event_origin
        offset = sum(o for start, o, length in self._events if start <= t < start + length)
        if self.settings.cable_angle_deg_per_m == 0.0:
            cos = self._cos
        else:
            cos = math.cos(math.radians(cable_angle(self.settings, self.cable_out)))
        return max(0.0, self.cable_out * cos - offset)

    def _head(self):
        """Return the pressure head at the payload now, m: the depth, plus the wave's part."""
        if self.sea is None:
            return self.depth
        return self.sea.pressure_head(self.sea_time, self.depth)

    def _sensed_depth(self):
        """Return the pressure head ``sensor_delay`` ago, m, interpolated in the history."""
        delay = self.settings.sensor_delay
        if delay == 0.0:
            return self._head()
        when = self.time - delay
        history = self._history
        (t0, d0) = history[0]
        if when <= t0 or len(history) == 1:
            return d0  # before there is history: the depth at the start
        # The history is pruned to start at or before ``when``: it lies in one of its spans.
        for t1, d1 in list(history)[1:]:
            if when <= t1:
                return d0 + (d1 - d0) * (when - t0) / (t1 - t0)
            t0, d0 = t1, d1
        return d0

    def measure(self):
        """
        Return a depth sensor reading now, m.

        The pressure head (in calm water the true depth) ``sensor_delay`` ago plus white
        noise, quantised to multiples of ``sensor_resolution`` when that is set.
        """
        noise = self.settings.noise_std
        reading = self._sensed_depth() + (self._rng.normal(0.0, noise) if noise > 0.0 else 0.0)
        resolution = self.settings.sensor_resolution
        if resolution > 0.0:
            reading = round(reading / resolution) * resolution
        return reading

    def _through_backlash(self, travel):
        """Return the pulses of ``travel`` (signed) that move the drum, taking up the play."""
        play = self.settings.backlash_pulses
        if play == 0.0:
            return travel
        if travel > 0.0:
            taken = min(self._play, travel)
            self._play -= taken
            return travel - taken
        taken = min(play - self._play, -travel)
        self._play += taken
        return travel + taken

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
        travel = self._through_backlash(travel)
        # The drum cannot reel in past the surface stop, nor pay out more cable than it has.
        if not self.held:
            self.cable_out = max(0.0, min(self.settings.cable_length,
                                          self.cable_out + self.payout_per_pulse * travel))
        self.time += dt
        if self.settings.sensor_delay > 0.0:
            self._remember()
        self.measured_depth = self.measure()
        return self.measured_depth

    def _remember(self):
        """Keep the pressure head now, dropping what is older than the sensor delay needs."""
        history = self._history
        history.append((self.time, self._head()))
        when = self.time - self.settings.sensor_delay
        while len(history) > 2 and history[1][0] <= when:
            history.popleft()
