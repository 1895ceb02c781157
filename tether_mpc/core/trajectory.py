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
Depth setpoints: cubic segments joined at rest (paper Section 2.4).

A cast plan is a start depth and a list of segments; each segment moves to a target depth in
``move_time`` seconds with zero speed at both ends, then holds there for ``hold_time`` seconds.
Depth is in metres, positive down.
"""

from dataclasses import dataclass
import math

import numpy as np

from .settings import finite_number
from .settings import setting
from .settings import Settings
from .settings import SettingsError

MOVING = 'moving'
HOLDING = 'holding'
DONE = 'done'

SEGMENT_KEYS = ('depth', 'move_time', 'hold_time')
PLAN_KEYS = ('start_depth', 'segments')


class CastPlanError(ValueError):
    """A cast plan that cannot be run; the message names the offending segment."""


@dataclass(frozen=True)
class TrajectorySettings(Settings):
    """Limits a planned move must respect."""

    max_depth: float = setting(
        10.0, 'm', 'Deepest setpoint allowed (cable length, site depth)', low=0.0, high=11000.0)
    speed_fraction: float = setting(
        0.8, '', 'Fraction of the motor speed and acceleration a planned move may use; '
        'the rest is left to the controller for disturbances', low=0.05, high=1.0, runtime=True)


def cubic_coefficients(x0, xf, tf):
    """
    Coefficients of the rest-to-rest cubic from ``x0`` to ``xf`` in ``tf`` seconds.

    Returns
    -------
    tuple of float
        ``(a0, a1, a2, a3)`` of ``x(t) = a0 + a1 t + a2 t^2 + a3 t^3``.

    """
    if not tf > 0.0:
        raise ValueError(f'move time must be positive, got {tf!r}')
    delta = xf - x0
    return (x0, 0.0, 3.0 * delta / tf ** 2, -2.0 * delta / tf ** 3)


def minimum_move_time(distance, max_speed, max_accel):
    """
    Shortest rest-to-rest cubic move over ``distance`` within speed and acceleration limits.

    The cubic's peak speed is ``1.5 d / tf`` (at mid-move) and its peak acceleration is
    ``6 d / tf^2`` (at the ends), so ``tf = max(1.5 d / v, sqrt(6 d / a))``.
    """
    distance = abs(distance)
    if distance == 0.0:
        return 0.0
    return max(1.5 * distance / max_speed, math.sqrt(6.0 * distance / max_accel))


@dataclass(frozen=True)
class Segment:
    """One move of a cast, resolved: start and end depth, move and hold time, start time."""

    start_depth: float
    depth: float
    move_time: float
    hold_time: float
    start_time: float

    @property
    def hold_start(self):
        """Time the move ends and the hold begins, s."""
        return self.start_time + self.move_time

    @property
    def end_time(self):
        """Time the hold ends, s."""
        return self.hold_start + self.hold_time


def _number(where, key, value):
    return finite_number(f'{where}: {key}', value, CastPlanError)


def _check_mapping(where, value, keys):
    """Refuse anything but a mapping whose keys are all among ``keys``."""
    if not isinstance(value, dict):
        raise CastPlanError(f'{where}: must be a mapping with {", ".join(keys)}, got {value!r}')
    unknown = sorted(set(value) - set(keys))
    if unknown:
        raise CastPlanError(f'{where}: unknown key(s) {", ".join(map(str, unknown))} '
                            f'(allowed: {", ".join(keys)})')


def _check_depth(where, key, depth, max_depth):
    if depth < 0.0:
        raise CastPlanError(f'{where}: {key} {depth} m is above the surface (depth is positive '
                            'down)')
    if depth > max_depth:
        raise CastPlanError(f'{where}: {key} {depth} m is past the maximum depth {max_depth} m')


class Trajectory:
    """
    Setpoint trajectory of a cast plan.

    Parameters
    ----------
    plan : dict
        ``{'start_depth': m, 'segments': [{'depth': m, 'move_time': s, 'hold_time': s}, ...]}``;
        ``move_time`` is optional (the shortest within the limits is used), ``hold_time``
        defaults to 0.
    limits : WinchLimits
        Motor limits, from which the speed and acceleration of auto-timed moves follow.
    settings : TrajectorySettings, optional
        Maximum depth and the fraction of the motor limits a move may use.
    start_time : float, optional
        Time the plan starts, s.

    Raises
    ------
    CastPlanError
        If the plan is malformed; the message names the offending segment.

    """

    def __init__(self, plan, limits, settings=None, start_time=0.0):
        self.settings = settings or TrajectorySettings()
        self.limits = limits
        self.start_time = float(start_time)
        self.segments = tuple(self._resolve(plan))
        # Per-segment columns, built once: setpoint() runs every control step.
        self._starts = np.array([s.start_time for s in self.segments])
        self._from = np.array([s.start_depth for s in self.segments])
        self._to = np.array([s.depth for s in self.segments])
        self._move_times = np.array([s.move_time for s in self.segments])

    @property
    def max_speed(self):
        """Fastest a planned move may go, m/s."""
        return self.settings.speed_fraction * self.limits.max_speed

    @property
    def max_accel(self):
        """Largest acceleration a planned move may use, m/s^2."""
        return self.settings.speed_fraction * self.limits.max_accel

    def _resolve(self, plan):
        _check_mapping('cast plan', plan, PLAN_KEYS)
        max_depth = self.settings.max_depth
        depth = _number('cast plan', 'start_depth', plan.get('start_depth', 0.0))
        _check_depth('cast plan', 'start_depth', depth, max_depth)
        raw_segments = plan.get('segments')
        if not isinstance(raw_segments, (list, tuple)) or not raw_segments:
            raise CastPlanError('cast plan: segments must be a non-empty list')
        t = self.start_time
        for index, raw in enumerate(raw_segments, start=1):
            where = f'segment {index}'
            _check_mapping(where, raw, SEGMENT_KEYS)
            if 'depth' not in raw:
                raise CastPlanError(f'{where}: depth is missing')
            target = _number(where, 'depth', raw['depth'])
            _check_depth(where, 'depth', target, max_depth)
            shortest = minimum_move_time(target - depth, self.max_speed, self.max_accel)
            if raw.get('move_time') is None:
                move_time = shortest
            else:
                move_time = _number(where, 'move_time', raw['move_time'])
                if move_time <= 0.0:
                    raise CastPlanError(f'{where}: move_time must be positive, got {move_time} s')
            hold_time = _number(where, 'hold_time', raw.get('hold_time', 0.0))
            if hold_time < 0.0:
                raise CastPlanError(f'{where}: hold_time must not be negative, got {hold_time} s')
            yield Segment(depth, target, move_time, hold_time, t)
            t += move_time + hold_time
            depth = target

    @property
    def end_time(self):
        """Time the last hold ends, s."""
        return self.segments[-1].end_time

    @property
    def duration(self):
        """Length of the whole plan, s."""
        return self.end_time - self.start_time

    @property
    def final_depth(self):
        """Depth the plan ends at, m."""
        return self.segments[-1].depth

    def setpoint(self, t):
        """
        Depth setpoint at time(s) ``t``.

        Before the start it is the start depth, after the end the final depth.

        Parameters
        ----------
        t : float or array_like
            Time(s), s.

        Returns
        -------
        float or numpy.ndarray
            Setpoint(s), m.

        """
        times = np.asarray(t, dtype=float)
        index = np.clip(np.searchsorted(self._starts, times, side='right') - 1,
                        0, len(self.segments) - 1)
        x0, xf, tf = self._from[index], self._to[index], self._move_times[index]
        tau = np.clip(times - self._starts[index], 0.0, None)
        # Zero-length moves are holds: treat them as already arrived.
        frac = np.where(tf > 0.0, np.clip(tau / np.where(tf > 0.0, tf, 1.0), 0.0, 1.0), 1.0)
        value = x0 + (xf - x0) * frac * frac * (3.0 - 2.0 * frac)
        return float(value) if value.ndim == 0 else value

    def preview(self, t, period, count):
        """
        Return the next ``count`` setpoints after ``t``, at ``t + period``, ``t + 2 period``, ...

        Returns
        -------
        numpy.ndarray
            Setpoints, m, shape ``(count,)``.

        """
        return self.setpoint(t + period * np.arange(1, count + 1))

    def phase(self, t):
        """
        Where the plan is at time ``t``.

        Returns
        -------
        tuple
            ``(state, segment_number)``: state is ``'moving'``, ``'holding'`` or ``'done'``;
            segment numbers count from 1 (0 before the start).

        """
        if t < self.start_time:
            return MOVING, 0
        if t >= self.end_time:
            return DONE, len(self.segments)
        index = int(np.searchsorted(self._starts, t, side='right')) - 1
        segment = self.segments[index]
        return (MOVING if t < segment.hold_start else HOLDING), index + 1

    def hold_mask(self, t):
        """Boolean array: True where ``t`` lies inside a hold (a move's end to its hold's end)."""
        times = np.asarray(t, dtype=float)
        mask = np.zeros(times.shape, dtype=bool)
        for segment in self.segments:
            if segment.hold_time > 0.0:
                mask |= (times >= segment.hold_start) & (times < segment.end_time)
        return mask


def move_plan(from_depth, to_depth, move_time=None, hold_time=0.0):
    """Return the cast plan of one move, as for a single depth command."""
    segment = {'depth': to_depth, 'hold_time': hold_time}
    if move_time is not None:
        segment['move_time'] = move_time
    return {'start_depth': from_depth, 'segments': [segment]}


__all__ = ['CastPlanError', 'SettingsError', 'Trajectory', 'TrajectorySettings',
           'cubic_coefficients', 'minimum_move_time', 'move_plan', 'MOVING', 'HOLDING', 'DONE']
