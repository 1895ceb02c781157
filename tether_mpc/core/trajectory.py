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
Depth is in metres, positive down. A plan may also start in motion (``start_speed``), so that a
new target given in the middle of a move continues smoothly from the setpoint's speed.

A hold may be "until settled" (``settle: {tolerance: m, time: s}``): it ends as soon as the
measured depth has stayed within ``tolerance`` of the segment's depth for ``time`` seconds,
and at the latest when ``hold_time`` (then its maximum) runs out. The planner, which hears the
depth, ends it with :meth:`Trajectory.end_hold`; without a depth (the offline simulator) every
hold runs to its maximum.
"""

from dataclasses import dataclass
from dataclasses import replace
import math

import numpy as np

from .settings import DepthEnvelope
from .settings import finite_number
from .settings import name_list
from .settings import quote
from .settings import setting
from .settings import Settings
from .settings import SettingsError
from .settings import WinchLimits

WAITING = 'waiting'
MOVING = 'moving'
HOLDING = 'holding'
DONE = 'done'

SEGMENT_KEYS = ('depth', 'move_time', 'hold_time', 'settle')
SETTLE_KEYS = ('tolerance', 'time')
MAX_SETTLE_TOLERANCE = 10.0  # m: a settle tolerance, at most
PLAN_KEYS = ('start_depth', 'start_speed', 'segments')

# Limits of a cast plan, so that no plan can stall the planner or the tools that read it.
# Characters of a plan's YAML text (file or cast_plan message), and values in it once its
# aliases are expanded: 1000 segments fit, and the planner reads the worst text in under 1 s.
MAX_PLAN_CHARS = 64 * 1024
MAX_PLAN_VALUES = 20000
MAX_SEGMENTS = 1000  # segments of a plan read from text (a Trajectory allows a lead-in more)
MIN_MOVE_TIME = 1.0e-3  # s: a move_time given in a plan; shorter ones divide by ~0
MAX_DURATION = 7 * 24 * 3600.0  # s: a move_time, a hold_time and the whole plan, at most
DEPTH_RESOLUTION = 1.0e-9  # m: a move shorter than this from rest is no move


class CastPlanError(ValueError):
    """A cast plan that cannot be run; the message names the offending segment."""


@dataclass(frozen=True)
class TrajectorySettings(Settings):
    """How hard a planned move may use the motor."""

    speed_fraction: float = setting(
        0.8, '', 'Fraction of the motor speed and acceleration a planned move may use; '
        'the rest is left to the controller for disturbances', low=0.05, high=0.9, runtime=True)


def cubic_coefficients(x0, xf, tf, v0=0.0):
    """
    Coefficients of the cubic from ``x0`` at speed ``v0`` to rest at ``xf`` in ``tf`` seconds.

    With ``v0 = 0`` this is the paper's rest-to-rest segment.

    Returns
    -------
    tuple of float
        ``(a0, a1, a2, a3)`` of ``x(t) = a0 + a1 t + a2 t^2 + a3 t^3``.

    """
    if not tf > 0.0:
        raise ValueError(f'move time must be positive, got {tf!r}')
    delta = xf - x0
    return (x0, v0, (3.0 * delta - 2.0 * v0 * tf) / tf ** 2, (v0 * tf - 2.0 * delta) / tf ** 3)


def _cubic_peaks(coefficients, tf):
    """Return the largest |speed| and |acceleration| of a cubic over ``[0, tf]``."""
    _, a1, a2, a3 = coefficients
    times = [0.0, tf]
    if a3 != 0.0 and 0.0 < -a2 / (3.0 * a3) < tf:
        times.append(-a2 / (3.0 * a3))  # where the speed peaks
    speed = max(abs(a1 + 2.0 * a2 * t + 3.0 * a3 * t * t) for t in times)
    accel = max(abs(2.0 * a2), abs(2.0 * a2 + 6.0 * a3 * tf))  # linear in t: ends
    return speed, accel


def _cubic_extremes(coefficients, tf):
    """Return the smallest and largest value of a cubic over ``[0, tf]``."""
    a0, a1, a2, a3 = coefficients
    roots = np.roots([3.0 * a3, 2.0 * a2, a1]) if (a3 or a2) else []
    times = [0.0, tf] + [r.real for r in roots if abs(r.imag) < 1e-12 and 0.0 < r.real < tf]
    values = [a0 + a1 * t + a2 * t * t + a3 * t ** 3 for t in times]
    return min(values), max(values)


def minimum_move_time(distance, max_speed, max_accel, start_speed=0.0):
    """
    Shortest cubic move over ``distance`` within speed and acceleration limits.

    From rest, the cubic's peak speed is ``1.5 d / tf`` (at mid-move) and its peak acceleration
    ``6 d / tf^2`` (at the ends), so ``tf = max(1.5 d / v, sqrt(6 d / a))``. Starting at
    ``start_speed`` (signed, in the direction of ``distance`` when positive) there is no closed
    form: the rest-to-rest time is lengthened in 2 % steps until both limits hold.
    """
    if start_speed == 0.0:
        distance = abs(distance)
        if distance < DEPTH_RESOLUTION:
            return 0.0  # nothing to move; shorter still would divide by ~0
        return max(1.5 * distance / max_speed, math.sqrt(6.0 * distance / max_accel))
    if abs(start_speed) > max_speed * (1.0 + 1e-9):
        raise ValueError(f'start speed {start_speed!r} m/s is above the limit {max_speed} m/s')
    # Room to stop first, then the rest-to-rest time from there, as a lower bound.
    tf = max(minimum_move_time(distance, max_speed, max_accel), 2.0 * abs(start_speed) / max_accel,
             1e-3)
    for _ in range(400):
        speed, accel = _cubic_peaks(cubic_coefficients(0.0, distance, tf, start_speed), tf)
        if speed <= max_speed * (1.0 + 1e-9) and accel <= max_accel * (1.0 + 1e-9):
            return tf
        tf *= 1.02
    raise ValueError(f'no cubic move of {distance} m from {start_speed} m/s fits the limits')


@dataclass(frozen=True)
class Segment:
    """One move of a cast, resolved: start and end depth, move and hold time, start time."""

    start_depth: float
    depth: float
    move_time: float
    hold_time: float
    start_time: float
    start_speed: float = 0.0
    settle: tuple = None  # (tolerance m, time s) of a hold "until settled", or None
    settled: bool = False  # the hold was ended early by :meth:`Trajectory.end_hold`

    @property
    def coefficients(self):
        """Return ``(a0, a1, a2, a3)`` of the move's cubic in time since its start."""
        if self.move_time <= 0.0:
            return (self.depth, 0.0, 0.0, 0.0)
        return cubic_coefficients(self.start_depth, self.depth, self.move_time, self.start_speed)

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


def _check_duration(where, key, seconds, shortest=0.0):
    """Refuse a move or hold time (s) too short to compute with or too long to run."""
    if seconds < shortest:
        raise CastPlanError(f'{where}: {key} {seconds:g} s is too short (at least '
                            f'{shortest:g} s; leave it out for the fastest move)')
    if seconds > MAX_DURATION:
        raise CastPlanError(f'{where}: {key} {seconds:g} s is too long (at most '
                            f'{MAX_DURATION:g} s)')


def _check_mapping(where, value, keys):
    """Refuse anything but a mapping whose keys are all among ``keys``."""
    if not isinstance(value, dict):
        raise CastPlanError(f'{where}: must be a mapping with {", ".join(keys)}, got '
                            f'{quote(value)}')
    unknown = sorted((key for key in value if key not in keys), key=str)
    if unknown:
        raise CastPlanError(f'{where}: unknown key(s) {name_list(unknown)} '
                            f'(allowed: {", ".join(keys)})')


def _check_settle(where, raw, hold_time):
    """Return ``(tolerance, time)`` of a segment's ``settle`` rule, or None without one."""
    if 'settle' not in raw:
        return None
    rule = raw['settle']
    _check_mapping(f'{where}: settle', rule, SETTLE_KEYS)
    for key in SETTLE_KEYS:
        if key not in rule:
            raise CastPlanError(f'{where}: settle: {key} is missing')
    tolerance = _number(f'{where}: settle', 'tolerance', rule['tolerance'])
    if not 0.0 < tolerance <= MAX_SETTLE_TOLERANCE:
        raise CastPlanError(f'{where}: settle: tolerance {tolerance:g} m must be above 0 and at '
                            f'most {MAX_SETTLE_TOLERANCE:g} m')
    seconds = _number(f'{where}: settle', 'time', rule['time'])
    if not seconds > 0.0:
        raise CastPlanError(f'{where}: settle: time must be positive, got {seconds:g} s')
    if not hold_time > 0.0:
        raise CastPlanError(f'{where}: settle needs a hold_time above 0 s (the longest the hold '
                            'may last)')
    if seconds > hold_time:
        raise CastPlanError(f'{where}: settle: time {seconds:g} s is longer than hold_time '
                            f'{hold_time:g} s, so it could never settle')
    return (tolerance, seconds)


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
        defaults to 0. ``start_speed`` (m/s, positive down, default 0) starts the first move
        in motion. A segment's ``settle: {tolerance: m, time: s}`` makes its hold one "until
        settled", ``hold_time`` (> 0) its maximum (see the module's description).
    limits : WinchLimits
        Motor limits, from which the speed and acceleration of auto-timed moves follow.
    settings : TrajectorySettings, optional
        The fraction of the motor limits a move may use.
    start_time : float, optional
        Time the plan starts, s.
    envelope : DepthEnvelope, optional
        The depth range setpoints must stay in (0 .. ``max_depth``).

    Raises
    ------
    CastPlanError
        If the plan is malformed; the message names the offending segment.

    """

    def __init__(self, plan, limits, settings=None, start_time=0.0, envelope=None):
        self.settings = settings or TrajectorySettings()
        self.envelope = envelope or DepthEnvelope()
        self.limits = limits
        self.start_time = float(start_time)
        self.segments = tuple(self._resolve(plan))
        self._columns()

    def _columns(self):
        # Per-segment columns, built once: setpoint() runs every control step.
        self._starts = np.array([s.start_time for s in self.segments])
        self._to = np.array([s.depth for s in self.segments])
        self._move_times = np.array([s.move_time for s in self.segments])
        self._coefficients = np.array([s.coefficients for s in self.segments])

    @classmethod
    def from_settings(cls, plan, settings, start_time=0.0):
        """Make the trajectory from a node's settings ``{class: instance}`` (limits, envelope)."""
        return cls(plan, settings[WinchLimits], settings[TrajectorySettings], start_time,
                   settings[DepthEnvelope])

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
        max_depth = self.envelope.max_depth
        depth = _number('cast plan', 'start_depth', plan.get('start_depth', 0.0))
        _check_depth('cast plan', 'start_depth', depth, max_depth)
        speed = _number('cast plan', 'start_speed', plan.get('start_speed', 0.0))
        if abs(speed) > self.max_speed * (1.0 + 1e-9):
            raise CastPlanError(f'cast plan: start_speed {speed} m/s is above the planning '
                                f'limit {self.max_speed:g} m/s')
        raw_segments = plan.get('segments')
        if not isinstance(raw_segments, (list, tuple)) or not raw_segments:
            raise CastPlanError('cast plan: segments must be a non-empty list')
        check_plan_size(plan, MAX_SEGMENTS + 1)  # one more: plan_from's lead-in
        t = self.start_time
        for index, raw in enumerate(raw_segments, start=1):
            where = f'segment {index}'
            _check_mapping(where, raw, SEGMENT_KEYS)
            if 'depth' not in raw:
                raise CastPlanError(f'{where}: depth is missing')
            target = _number(where, 'depth', raw['depth'])
            _check_depth(where, 'depth', target, max_depth)
            if raw.get('move_time') is None:
                try:
                    move_time = minimum_move_time(target - depth, self.max_speed,
                                                  self.max_accel, speed)
                except ValueError as error:
                    raise CastPlanError(f'{where}: {error}') from None
            else:
                move_time = _number(where, 'move_time', raw['move_time'])
                if move_time <= 0.0:
                    raise CastPlanError(f'{where}: move_time must be positive, got {move_time} s')
                _check_duration(where, 'move_time', move_time, MIN_MOVE_TIME)
            hold_time = _number(where, 'hold_time', raw.get('hold_time', 0.0))
            if hold_time < 0.0:
                raise CastPlanError(f'{where}: hold_time must not be negative, got {hold_time} s')
            _check_duration(where, 'hold_time', hold_time)
            settle = _check_settle(where, raw, hold_time)
            if t + move_time + hold_time - self.start_time > MAX_DURATION:
                raise CastPlanError(f'{where}: the plan would last more than {MAX_DURATION:g} s')
            segment = Segment(depth, target, move_time, hold_time, t, speed, settle)
            if speed and move_time > 0.0:
                # Turning round from a speed overshoots: it must stay inside the depth range.
                low, high = _cubic_extremes(segment.coefficients, move_time)
                if low < -1e-9 or high > max_depth + 1e-9:
                    raise CastPlanError(
                        f'{where}: turning round from {speed:g} m/s would take the setpoint '
                        f'to {low if low < 0.0 else high:.3f} m, outside 0 .. {max_depth} m')
            yield segment
            t += move_time + hold_time
            depth, speed = target, 0.0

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
        value = self._evaluate(t, 0)
        return float(value) if value.ndim == 0 else value

    def depth_rate(self, t):
        """Setpoint depth rate at time(s) ``t``, m/s (positive down); 0 outside the moves."""
        value = self._evaluate(t, 1)
        return float(value) if value.ndim == 0 else value

    def _evaluate(self, t, derivative):
        times = np.asarray(t, dtype=float)
        index = np.clip(np.searchsorted(self._starts, times, side='right') - 1,
                        0, len(self.segments) - 1)
        tf = self._move_times[index]
        tau = np.clip(times - self._starts[index], 0.0, None)
        moving = tau < tf
        tau = np.minimum(tau, tf)
        a0, a1, a2, a3 = np.moveaxis(self._coefficients[index], -1, 0)
        if derivative == 0:
            value = a0 + tau * (a1 + tau * (a2 + tau * a3))
            # Exactly the target once arrived (and for zero-length moves), free of rounding.
            return np.where(moving, value, self._to[index])
        return np.where(moving, a1 + tau * (2.0 * a2 + 3.0 * tau * a3), 0.0)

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
            ``(state, segment_number)``: state is ``'waiting'`` (before the start),
            ``'moving'``, ``'holding'`` or ``'done'``; segment numbers count from 1.

        """
        if t < self.start_time:
            return WAITING, 0
        if t >= self.end_time:
            return DONE, len(self.segments)
        index = int(np.searchsorted(self._starts, t, side='right')) - 1
        segment = self.segments[index]
        return (MOVING if t < segment.hold_start else HOLDING), index + 1

    def remaining_plan(self, t):
        """
        Return the plan still to run at ``t``, as a cast plan dict without a start.

        The current segment on: its hold shortened by what has passed (none left once done);
        an interrupted move gets no ``move_time``, so it is timed afresh from the limits (the
        payload resumes from rest, wherever it is). Used to continue after a safety hold. Each
        segment keeps its ``settle`` rule; the current hold keeps it only while more than its
        settle time is left (else it runs out, as it would have).
        """
        phase, number = self.phase(t)
        index = min(max(number, 1), len(self.segments)) - 1
        current = self.segments[index]
        if phase == HOLDING:
            hold = max(current.end_time - t, 0.0)
        elif phase == DONE:
            hold = 0.0
        else:
            hold = current.hold_time
        rest = [_with_settle({'depth': s.depth, 'move_time': s.move_time,
                              'hold_time': s.hold_time}, s)
                for s in self.segments[index + 1:]]
        first = {'depth': current.depth, 'hold_time': hold}
        if phase != DONE and hold > 0.0:  # the settle rule goes on while hold time is left
            first = _with_settle(first, current, hold)
        return {'segments': [first] + rest}

    def end_hold(self, t):
        """
        Return this plan with the hold under way ended at ``t``: the rest of it re-timed.

        For a hold "until settled" that has settled. The segments after it start earlier by
        the hold time saved, unchanged otherwise; the plan's start, the current segment's move
        and its ``hold_start`` stay as they were.

        Parameters
        ----------
        t : float
            Time the hold is to end, s; within the hold under way.

        Returns
        -------
        Trajectory
            A new trajectory (this one is left as it was).

        Raises
        ------
        ValueError
            If no hold is under way at ``t``.

        """
        phase, number = self.phase(t)
        if phase != HOLDING:
            raise ValueError(f'no hold is under way at {t:g} s')
        index = number - 1
        current = self.segments[index]
        kept = min(max(t - current.hold_start, 0.0), current.hold_time)
        saved = current.hold_time - kept
        segments = list(self.segments)
        segments[index] = replace(current, hold_time=kept, settled=True)
        for later in range(index + 1, len(segments)):
            segments[later] = replace(segments[later],
                                      start_time=segments[later].start_time - saved)
        trajectory = object.__new__(Trajectory)
        trajectory.__dict__.update(self.__dict__)
        trajectory.segments = tuple(segments)
        trajectory._columns()
        return trajectory

    def hold_mask(self, t):
        """Boolean array: True where ``t`` lies inside a hold (a move's end to its hold's end)."""
        times = np.asarray(t, dtype=float)
        mask = np.zeros(times.shape, dtype=bool)
        for segment in self.segments:
            if segment.hold_time > 0.0:
                mask |= (times >= segment.hold_start) & (times < segment.end_time)
        return mask


def _with_settle(segment, resolved, hold=None):
    """Return the plan ``segment`` dict with the ``settle`` rule of ``resolved``, if it has one."""
    if resolved.settle is None:
        return segment
    tolerance, seconds = resolved.settle
    if hold is not None and seconds > hold:
        return segment  # too little of the hold is left to settle in: it runs out, as it would
    return dict(segment, settle={'tolerance': tolerance, 'time': seconds})


def resample_preview(values, spacing, offset, period, count):
    """
    Setpoints on a controller's grid from a preview sampled on another.

    Parameters
    ----------
    values : array_like
        Preview setpoints at ``0, spacing, 2 spacing, ...`` s after the preview's time, m.
    spacing : float
        Time between preview samples, s.
    offset : float
        How long after the preview's time the controller steps, s.
    period : float
        The controller's period, s.
    count : int
        Setpoints wanted, at ``offset + period``, ``offset + 2 period``, ...

    Returns
    -------
    numpy.ndarray
        Linearly interpolated setpoints, m; past the preview's end its last value.

    """
    values = np.asarray(values, dtype=float)
    wanted = offset + period * np.arange(1, count + 1)
    return np.interp(wanted, spacing * np.arange(values.size), values)


def check_plan_size(plan, most=MAX_SEGMENTS):
    """Return ``plan``; refuse it if it has more than ``most`` segments."""
    segments = plan.get('segments') if isinstance(plan, dict) else None
    if isinstance(segments, (list, tuple)) and len(segments) > most:
        raise CastPlanError(f'cast plan: {len(segments)} segments, more than the {most} '
                            'accepted')
    return plan


def takes_no_time(plan):
    """
    Return True if ``plan`` is well formed but would run for no time at all.

    That is: it starts at rest and every segment stays where it starts (within
    ``DEPTH_RESOLUTION``), with neither a ``move_time`` nor a ``hold_time``. A malformed plan
    gives False, for :class:`Trajectory` to refuse with its reason.
    """
    try:
        depth = finite_number('start_depth', plan.get('start_depth', 0.0), CastPlanError)
        if finite_number('start_speed', plan.get('start_speed', 0.0), CastPlanError):
            return False
        for segment in plan['segments']:
            target = finite_number('depth', segment['depth'], CastPlanError)
            if (segment.get('move_time') is not None or segment.get('hold_time')
                    or abs(target - depth) >= DEPTH_RESOLUTION):
                return False
            depth = target
    except (AttributeError, KeyError, TypeError, CastPlanError):
        return False
    return True


def move_plan(from_depth, to_depth, move_time=None, hold_time=0.0, start_speed=0.0):
    """Return the cast plan of one move, as for a single depth command."""
    segment = {'depth': to_depth, 'hold_time': hold_time}
    if move_time is not None:
        segment['move_time'] = move_time
    return {'start_depth': from_depth, 'start_speed': start_speed, 'segments': [segment]}


# m: a plan that starts this close to where the setpoint is starts from there as written.
START_TOLERANCE = 0.05


def plan_from(plan, depth, depth_rate=0.0):
    """
    Return ``plan`` as run from where the setpoint is now.

    Parameters
    ----------
    plan : dict
        A cast plan (the offline simulator's format).
    depth : float
        Setpoint depth now, m (positive down).
    depth_rate : float
        Setpoint depth's rate of change now, m/s (positive down).

    Returns
    -------
    dict
        ``plan`` itself when it starts within ``START_TOLERANCE`` of ``depth`` at rest;
        otherwise the plan led in by a first move from ``depth`` (continuing at ``depth_rate``) to
        the plan's ``start_depth``, timed from the limits, so a new plan never makes the
        setpoint jump. A malformed plan is returned as is, for :class:`Trajectory` to refuse
        with its reason.

    """
    if not (isinstance(plan, dict) and isinstance(plan.get('segments'), list)):
        return plan
    try:
        start = finite_number('start_depth', plan.get('start_depth', 0.0), CastPlanError)
    except CastPlanError:
        return plan
    if not depth_rate and abs(start - depth) <= START_TOLERANCE:
        return plan
    return {'start_depth': depth, 'start_speed': depth_rate,
            'segments': [{'depth': start}] + plan['segments']}


__all__ = ['CastPlanError', 'SettingsError', 'Trajectory', 'TrajectorySettings',
           'check_plan_size', 'cubic_coefficients', 'minimum_move_time', 'move_plan',
           'plan_from', 'takes_no_time', 'MAX_DURATION', 'MAX_PLAN_CHARS', 'MAX_PLAN_VALUES',
           'MAX_SEGMENTS', 'MAX_SETTLE_TOLERANCE', 'MIN_MOVE_TIME', 'SETTLE_KEYS',
           'resample_preview', 'START_TOLERANCE',
           'WAITING', 'MOVING', 'HOLDING', 'DONE']
