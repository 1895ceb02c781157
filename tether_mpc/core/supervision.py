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
What each running node watches besides its core job: timeouts, sensor plausibility, geometry.

The settings here belong to one node each (see ``core.node_settings.NODE_SETTINGS``); the logic
is plain Python so it is tested without ROS and shared by the nodes and the hardware drivers.
"""

from dataclasses import dataclass
import math

from .settings import setting
from .settings import Settings
from .settings import SettingsError


@dataclass(frozen=True)
class SensorCheckSettings(Settings):
    """Plausibility checks and tare of the depth sensor node."""

    min_pressure: float = setting(
        30000.0, 'Pa', 'Lowest absolute pressure taken as a reading; below is a sensor fault',
        low=0.0, high=200000.0, runtime=True)
    max_pressure: float = setting(
        3.1e6, 'Pa', 'Highest absolute pressure taken as a reading (the MS5837-30BA reads to '
        '30 bar)', low=100000.0, high=1.0e8, runtime=True)
    max_vertical_speed: float = setting(
        2.0, 'm/s', 'Fastest the payload can really move; a faster change between readings is a '
        'glitch', low=0.01, high=100.0, runtime=True)
    jump_margin: float = setting(
        0.05, 'm', 'Change allowed between readings beyond max_vertical_speed (noise, waves)',
        low=0.0, high=10.0, runtime=True)
    jump_confirm_samples: int = setting(
        3, 'samples', 'Readings in a row that must agree at a new level before an impossible '
        'jump is believed (a real displacement, not a glitch)', low=1, high=100, runtime=True)
    sensor_timeout: float = setting(
        0.5, 's', 'Warn that the sensor is silent after this long without a reading', low=0.01,
        high=60.0, runtime=True)
    tare_at_start: bool = setting(
        False, '', 'Take the first readings as the surface (payload known to be at the surface '
        'at start)')
    tare_samples: int = setting(20, 'samples', 'Readings averaged for a surface tare', low=1,
                                high=10000, runtime=True)
    tare_max_cable_out: float = setting(
        0.3, 'm', 'A tare is refused when winch/cable_out is more than this: the payload '
        'cannot be deeper than the cable paid out, so only then is it known to be at the surface',
        low=0.0, high=2.0, runtime=True)
    tare_max_change: float = setting(
        5000.0, 'Pa', 'A requested tare is refused when its surface differs from the current '
        'surface_pressure by more than this (a plausible weather change; 1000 Pa is 0.1 m of '
        'water); set surface_pressure by hand for a new site', low=100.0, high=20000.0,
        runtime=True)
    tare_max_spread: float = setting(
        0.1, 'm', 'A tare is refused when its readings span more than this depth: the payload '
        'is moving, not floating at the surface (noise and waves stay below)', low=0.001,
        high=1.0, runtime=True)
    sensor_output: str = setting(
        'pt', '', 'What the sensor board is asked to send: pt (compensated pressure and '
        'temperature) or raw (D1, D2 and the PROM, compensated here)', choices=('pt', 'raw'))

    def check(self):
        if self.min_pressure >= self.max_pressure:
            raise SettingsError(f'min_pressure ({self.min_pressure} Pa) must be below '
                                f'max_pressure ({self.max_pressure} Pa)')


@dataclass(frozen=True)
class StepperSettings(Settings):
    """The stepper driver node: command watchdog and drum geometry."""

    command_timeout: float = setting(
        0.25, 's', 'Stop the motor (ramp down at max_pulse_accel) when no speed command has '
        'come for this long', low=0.01, high=60.0, runtime=True)
    drum_diameter: float = setting(
        0.0, 'm', 'Effective drum diameter (with the cable layer); 0 converts with '
        'depth_per_pulse instead of the geometry', low=0.0, high=10.0)
    steps_per_revolution: int = setting(200, 'steps/rev', 'Full steps per motor revolution',
                                        low=1, high=100000)
    microsteps: int = setting(1, '', 'Microstep setting of the driver', low=1, high=256)
    gear_ratio: float = setting(1.0, '', 'Motor turns per drum turn (worm gear)', low=0.001,
                                high=10000.0)
    initial_cable_out: float = setting(0.0, 'm', 'Cable paid out at start', low=0.0,
                                       high=11000.0)

    def cable_per_pulse(self, limits):
        """Return cable paid out per step pulse, m: from the geometry, or ``depth_per_pulse``."""
        if self.drum_diameter <= 0.0:
            return limits.depth_per_pulse
        pulses_per_turn = self.steps_per_revolution * self.microsteps * self.gear_ratio
        return math.pi * self.drum_diameter / pulses_per_turn


@dataclass(frozen=True)
class PublisherSettings(Settings):
    """How the trajectory publisher streams setpoints and starts a cast."""

    publish_period: float = setting(
        0.05, 's', 'Period of the setpoint and preview messages (use the control period)',
        low=0.001, high=1.0)
    preview_time: float = setting(
        10.0, 's', 'How far ahead the preview reaches; at least the controller horizon plus '
        'preview_period', low=0.0, high=600.0)
    preview_period: float = setting(
        0.25, 's', 'Period of the preview messages (also sent at once on every new plan); the '
        'controller reads each one for as long as it is fresh, so it need not come every '
        'control period', low=0.001, high=10.0)
    cast_file: str = setting('', '', 'Cast plan YAML to run at start; empty: wait for commands')
    start_delay: float = setting(
        2.0, 's', 'Wait this long before running cast_file, counted from when '
        'wait_for_subscribers listen', low=0.0, high=3600.0)
    wait_for_subscribers: int = setting(
        1, '', 'Subscribers of depth_setpoint_preview (the controller, a recorder) to wait for '
        'before counting start_delay', low=0, high=100)


class Watchdog:
    """
    Tells how long since something was last seen; times in seconds on any one clock.

    Parameters
    ----------
    timeout : float
        Age beyond which :meth:`expired` is true, s.

    """

    def __init__(self, timeout):
        self.timeout = float(timeout)
        self.last = None

    def retune(self, timeout):
        """Take a new timeout (s) while running."""
        self.timeout = float(timeout)

    def feed(self, now):
        """Record that the watched thing was seen at ``now``."""
        self.last = float(now)

    def age(self, now):
        """Return seconds since last seen (infinite if never)."""
        return math.inf if self.last is None else now - self.last

    def expired(self, now):
        """Return True if never seen or not seen for longer than the timeout."""
        return self.age(now) > self.timeout


class PressureCheck:
    """
    Accepts or refuses each pressure reading: finite, in range, no impossible jump.

    A jump too fast for the payload is refused, unless ``jump_confirm_samples`` readings in a
    row agree with each other at the new level: then it is real (the payload was displaced, or
    the sensor was re-zeroed) and the new level is taken.

    Parameters
    ----------
    settings : SensorCheckSettings
    pascal_per_metre : float
        Pressure per metre of depth, Pa/m (turns the speed limit into a pressure change).

    """

    def __init__(self, settings, pascal_per_metre):
        self.settings = settings
        self.pascal_per_metre = float(pascal_per_metre)
        self._last = None          # (time, pressure) last accepted
        self._candidates = []      # refused jump readings in a row: (time, pressure)

    def retune(self, settings, pascal_per_metre=None):
        """Take new :class:`SensorCheckSettings` (and pressure per metre, Pa/m) while running."""
        self.settings = settings
        if pascal_per_metre is not None:
            self.pascal_per_metre = float(pascal_per_metre)

    def _allowed_change(self, dt):
        s = self.settings
        return (s.max_vertical_speed * max(dt, 0.0) + s.jump_margin) * self.pascal_per_metre

    def check(self, now, pressure):
        """
        Judge one reading taken at ``now`` (s).

        Returns
        -------
        tuple of str or None
            None if accepted, otherwise ``(kind, reason)``: kind is ``'not finite'``,
            ``'out of range'`` or ``'jump'``.

        """
        s = self.settings
        if not (isinstance(pressure, (int, float)) and math.isfinite(pressure)):
            return 'not finite', f'pressure is not a finite number ({pressure!r})'
        if not s.min_pressure <= pressure <= s.max_pressure:
            return 'out of range', (f'pressure {pressure:.6g} Pa is outside the sensor range '
                                    f'{s.min_pressure:.0f} .. {s.max_pressure:.0f} Pa')
        if self._last is not None:
            then, before = self._last
            change = pressure - before
            if abs(change) > self._allowed_change(now - then):
                return self._judge_jump(now, pressure, change / self.pascal_per_metre,
                                        now - then)
        self._candidates.clear()
        self._last = (now, pressure)
        return None

    def _judge_jump(self, now, pressure, jump_m, dt):
        if self._candidates:
            then, before = self._candidates[-1]
            if abs(pressure - before) > self._allowed_change(now - then):
                self._candidates.clear()
        self._candidates.append((now, pressure))
        if len(self._candidates) >= self.settings.jump_confirm_samples:
            self._candidates.clear()
            self._last = (now, pressure)
            return None
        return 'jump', (f'depth jumped {jump_m:+.3f} m in {dt:.3f} s, faster than the payload '
                        f'can move ({self.settings.max_vertical_speed:g} m/s); waiting for it '
                        'to be confirmed')

    def reset(self):
        """Forget the history (after a tare or a sensor restart)."""
        self._last = None
        self._candidates.clear()


def tare_refusal(settings, readings, surface_pressure, pascal_per_metre, cable_out=None,
                 check_change=True):
    """
    Tell why a tare over ``readings`` must be refused, or None if it is physically right.

    Parameters
    ----------
    settings : SensorCheckSettings
        The thresholds (``tare_max_cable_out``, ``tare_max_spread``, ``tare_max_change``).
    readings : sequence of float
        The accepted pressure readings of the tare, Pa.
    surface_pressure : float
        The surface pressure in use, Pa.
    pascal_per_metre : float
        Pressure per metre of depth, Pa/m.
    cable_out : float, optional
        Cable paid out, m (None: not known, the rule is not applied).
    check_change : bool, optional
        Apply ``tare_max_change``; False for the start tare, whose surface is not known yet.

    Returns
    -------
    str or None
        The reason, naming the rule and its setting.

    """
    if cable_out is not None and not cable_out <= settings.tare_max_cable_out:
        return (f'winch/cable_out is {cable_out:.3f} m, more than tare_max_cable_out '
                f'{settings.tare_max_cable_out:g} m: the payload may be below the surface')
    spread = (max(readings) - min(readings)) / pascal_per_metre
    if not spread <= settings.tare_max_spread:
        return (f'the readings span {spread:.3f} m, more than tare_max_spread '
                f'{settings.tare_max_spread:g} m: the payload is moving')
    change = sum(readings) / len(readings) - surface_pressure
    if check_change and not abs(change) <= settings.tare_max_change:
        return (f'the pressure is {change:+.0f} Pa ({change / pascal_per_metre:+.2f} m) from '
                f'the surface pressure {surface_pressure:.0f} Pa, more than tare_max_change '
                f'{settings.tare_max_change:g} Pa: the payload is not at the surface')
    return None
