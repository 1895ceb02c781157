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
What the winch believes after a restart, from what it kept on disk (``state_dir``).

Three nodes keep a state (the files themselves are ``io.state_store``'s); the rules of what
each one believes when it starts again are here, ROS-free:

- ``stepper_pfm`` (:class:`CableOutRestart`): the cable out, the latched stops, whether it
  stopped cleanly and whether its count was known. A first start takes ``initial_cable_out``;
  a clean stop, the count exactly and its latches; an unclean stop, the count give or take
  what the motor could pay out between two writes (:func:`cable_uncertainty`), cross-checked
  against the first depth reading (the depth cannot exceed the cable out). A damaged file, a
  failed cross-check or a count already unknown leave the cable out UNKNOWN: paying out is held
  (:data:`~tether_mpc.core.safety.CABLE_UNKNOWN`), reeling in is not, until the payload is seen
  at the surface, where the count starts again from the measured depth.
- ``depth_sensor`` (:func:`stored_tare`): the surface pressure of the last tare, used at start
  instead of ``tare_at_start``.
- ``trajectory_publisher`` (:func:`plan_to_resume`, :func:`recovery_plan`): whether a plan was
  running; after an unclean stop mid-plan, once a depth is heard, a recovery plan per
  :class:`RestartSettings` (hold where the payload is, or come up slowly to the surface).

Depths and cable out m (positive down), pressures Pa, speeds m/s, times s.
"""

from dataclasses import dataclass
import math

from .settings import setting
from .settings import Settings
from .trajectory import DONE
from .trajectory import HOLDING
from .trajectory import minimum_move_time
from .trajectory import move_plan
from .trajectory import MOVING
from .trajectory import WAITING

# How the stored count is taken at start (CableOutRestart.status).
FIRST = 'first start'
CLEAN = 'clean'
CHECKING = 'unclean: checking against the depth'
CHECKED = 'unclean: checked against the depth'
UNKNOWN = 'unknown'
SURFACED = 'surfaced'   # was unknown; the payload was seen at the surface
# s: the stepper writes its state at most this often while the cable out changes.
WRITE_PERIOD = 0.25
# m: a depth this much deeper than the stored cable out plus its uncertainty means the count
# is wrong (sensor noise, waves and a weather change of the tare stay well below).
CROSS_CHECK_TOLERANCE = 0.3
# m: the payload is at the surface at a depth this close to surface_margin (or 0, if deeper).
SURFACE_TOLERANCE = 0.1
# The cast states in which a plan runs (a paused one runs again on release).
RUNNING = (MOVING, HOLDING, 'paused')
RECOVERY = 'restart recovery'
HOLD = 'hold'
SURFACE = 'surface'
# Characters of the interrupted plan's source kept in the recovery plan's source.
MAX_OLD_SOURCE = 100


@dataclass(frozen=True)
class RestartSettings(Settings):
    """What the planner does after the stack stopped uncleanly in the middle of a plan."""

    restart_action: str = setting(
        SURFACE, '', 'After an unclean stop mid-plan (state_dir set), once a depth is heard: '
        'hold (hold where the payload is) or surface (come up to 0 m at restart_speed)',
        choices=(HOLD, SURFACE))
    restart_speed: float = setting(
        0.1, 'm/s', 'Peak speed of the restart recovery to the surface (never faster than the '
        'planning limit)', low=0.05, high=1.0)


def cable_uncertainty(max_pulse_rate, interval, cable_per_pulse):
    """
    Return how far the stored cable out can be from the truth after an unclean stop, m.

    Parameters
    ----------
    max_pulse_rate : float
        The motor's pulse-rate limit, Hz.
    interval : float
        Longest time between two state writes while the motor turns, s.
    cable_per_pulse : float
        Cable paid out per pulse, m.

    """
    return abs(max_pulse_rate) * max(interval, 0.0) * abs(cable_per_pulse)


def _number(state, key):
    value = state.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f'{key} is {value!r:.40}, not a finite number')
    return float(value)


def _flag(state, key):
    value = state.get(key)
    if not isinstance(value, bool):
        raise ValueError(f'{key} is {value!r:.40}, not true or false')
    return value


def stepper_state(cable_out, latches, known, clean, utc):
    """Return the state ``stepper_pfm`` keeps: cable out m, latches, flags, UTC s."""
    return {'cable_out': float(cable_out), 'latches': [str(latch) for latch in latches],
            'cable_out_known': bool(known), 'clean': bool(clean), 'utc': float(utc)}


def parse_stepper_state(state):
    """
    Return ``(cable_out, latches, known, clean, utc)`` of a stored stepper state.

    Raises
    ------
    ValueError
        With the reason, when a field is missing or of the wrong kind (a sound file of
        another version is not believed either).

    """
    cable_out = _number(state, 'cable_out')
    latches = state.get('latches')
    if not isinstance(latches, list) or not all(isinstance(x, str) and 0 < len(x) <= 200
                                                for x in latches) or len(latches) > 20:
        raise ValueError(f'latches is {latches!r:.60}, not a short list of reasons')
    return (cable_out, list(dict.fromkeys(latches)), _flag(state, 'cable_out_known'),
            _flag(state, 'clean'), _number(state, 'utc'))


def write_due(written, state, since_write, period=WRITE_PERIOD):
    """
    Return whether the stepper's ``state`` must be written now.

    Parameters
    ----------
    written : dict or None
        The state last written (None: none yet).
    state : dict
        The state now (:func:`stepper_state`; its ``utc`` is not compared).
    since_write : float
        Time since the last write, s.
    period : float, optional
        Shortest time between writes for a change of the cable out alone, s.

    Returns
    -------
    bool
        True at once for a first write, a change of the latches, of whether the count is known
        or of ``clean``; for a change of the cable out only once ``period`` has passed.

    """
    if written is None:
        return True
    if any(written.get(key) != state[key] for key in ('latches', 'cable_out_known', 'clean')):
        return True
    return written.get('cable_out') != state['cable_out'] and since_write >= period


@dataclass(frozen=True)
class CableOutDecision:
    """
    What the stepper is to believe of the cable out, and what to say about it.

    Attributes
    ----------
    cable_out : float
        The count to take, m.
    known : bool
        Whether it is believed (False: paying out is held).
    latches : tuple of str
        Latched stops to restore.
    level : str
        ``'info'``, ``'warning'`` or ``'error'``: how loud to log ``message``.
    message : str
        What was decided and why, with its numbers.

    """

    cable_out: float
    known: bool
    latches: tuple
    level: str
    message: str


class CableOutRestart:
    """
    The stepper's restart rules for the cable out.

    Parameters
    ----------
    uncertainty : float
        How far an unclean stop's stored count can be from the truth, m
        (:func:`cable_uncertainty`).
    surface_margin : float
        The envelope's ``surface_margin``, m.
    max_cable_out : float
        The cable-out limit, m: the count taken while the cable out is unknown (the most that
        can be out, so that every rule on it errs safe: no tare, no paying out).

    """

    def __init__(self, uncertainty, surface_margin, max_cable_out):
        self.uncertainty = float(uncertainty)
        self.surface_margin = float(surface_margin)
        self.max_cable_out = float(max_cable_out)
        self.status = FIRST
        self.stored = None  # the unclean stop's count, while it waits for its cross-check

    @property
    def known(self):
        """Return whether the cable out is believed."""
        return self.status in (FIRST, CLEAN, CHECKED, SURFACED)

    def _unknown(self, why, depth=None):
        self.status = UNKNOWN
        self.stored = None
        count = self.max_cable_out if depth is None else max(self.max_cable_out, depth)
        return count, (f'cable out UNKNOWN: {why}; paying out is held (reeling in is not) until '
                       'the payload is seen at the surface, within '
                       f'{self.surface_depth():g} m; counting from {count:g} m meanwhile')

    def surface_depth(self):
        """Return the deepest depth at which the payload counts as at the surface, m."""
        return max(self.surface_margin, 0.0) + SURFACE_TOLERANCE

    def start(self, state, problem, initial_cable_out, now_utc):
        """
        Decide what to believe at start from a state file's ``(state, problem)``.

        Parameters
        ----------
        state : dict or None
            The stored state (None: no file, or a damaged one).
        problem : str or None
            Why the file was refused, if it was.
        initial_cable_out : float
            ``initial_cable_out``, m: taken at a first start.
        now_utc : float
            UTC now, s since the epoch (for the state's age).

        Returns
        -------
        CableOutDecision

        """
        if state is None and problem is None:
            self.status = FIRST
            return CableOutDecision(float(initial_cable_out), True, (), 'info',
                                    f'no state kept yet (first start): cable out '
                                    f'{initial_cable_out:g} m (initial_cable_out)')
        if state is not None:
            try:
                cable_out, latches, known, clean, utc = parse_stepper_state(state)
            except ValueError as error:
                problem = f'stored state refused: {error}'
        if problem is not None:
            count, text = self._unknown(problem)
            return CableOutDecision(count, False, (), 'error', text)
        age = f'{now_utc - utc:.0f} s old'
        kept = f'; latched stops restored: {", ".join(latches)}' if latches else ''
        if not known:
            count, text = self._unknown(f'the stored state ({age}) says the count was already '
                                        'unknown')
            return CableOutDecision(count, False, tuple(latches), 'error', text + kept)
        if clean:
            self.status = CLEAN
            return CableOutDecision(cable_out, True, tuple(latches), 'info',
                                    f'clean stop before ({age}): cable out {cable_out:.4f} m'
                                    + kept)
        self.status = CHECKING
        self.stored = cable_out
        return CableOutDecision(cable_out, False, tuple(latches), 'warning',
                                f'UNCLEAN stop before ({age}): stored cable out '
                                f'{cable_out:.4f} m, uncertain by {self.uncertainty:.3f} m; '
                                'paying out is held until the first depth reading checks it'
                                + kept)

    def depth(self, depth):
        """
        Take a depth reading (m); return a new :class:`CableOutDecision`, or None for no change.

        While checking, the first reading decides: deeper than the stored count plus its
        uncertainty and :data:`CROSS_CHECK_TOLERANCE`, the count is wrong (unknown); else the
        count is the larger of the stored one and the depth. While unknown, a reading at the
        surface (:meth:`surface_depth`) makes the count the measured depth.
        """
        if self.status == CHECKING:
            stored = self.stored
            limit = stored + self.uncertainty + CROSS_CHECK_TOLERANCE
            if depth > limit:
                count, text = self._unknown(
                    f'the payload is at {depth:.3f} m, deeper than the stored cable out '
                    f'{stored:.4f} m + {self.uncertainty:.3f} m uncertainty + '
                    f'{CROSS_CHECK_TOLERANCE:g} m tolerance allow: the count is wrong', depth)
                return CableOutDecision(count, False, (), 'error', text)
            self.status = CHECKED
            self.stored = None
            count = max(stored, depth)
            return CableOutDecision(count, True, (), 'warning',
                                    f'stored cable out {stored:.4f} m checked against the depth '
                                    f'{depth:.3f} m (at most {limit:.3f} m allowed): cable out '
                                    f'{count:.4f} m; paying out allowed again')
        if self.status == UNKNOWN and depth <= self.surface_depth():
            self.status = SURFACED
            return CableOutDecision(depth, True, (), 'warning',
                                    f'the payload is at the surface ({depth:.3f} m, within '
                                    f'{self.surface_depth():g} m): the cable out is counted from '
                                    f'{depth:.3f} m again; paying out allowed again')
        return None


def stored_tare(state, low, high):
    """
    Return ``(surface_pressure, utc)`` of ``depth_sensor``'s stored tare.

    Parameters
    ----------
    state : dict
        The stored state.
    low, high : float
        The range a surface pressure may have, Pa (``surface_pressure``'s).

    Raises
    ------
    ValueError
        With the reason, when it holds no believable tare.

    """
    pressure = _number(state, 'surface_pressure')
    if not low <= pressure <= high:
        raise ValueError(f'surface_pressure {pressure:.6g} Pa is outside {low:g} .. {high:g} Pa')
    return pressure, _number(state, 'utc')


def planner_state(cast, clean, utc, pending=None):
    """
    Return the state ``trajectory_publisher`` keeps.

    Parameters
    ----------
    cast : dict
        The cast state now (``state``, ``plan``, ``source``).
    clean : bool
        True when written by a clean stop: nothing runs any more.
    utc : float
        UTC now, s since the epoch.
    pending : tuple, optional
        ``(source, plan)`` of an interrupted plan whose recovery has not started yet: it is
        kept as running, so that a second unclean stop still knows of it.

    """
    if clean:
        return {'running': False, 'state': DONE, 'plan': int(cast['plan']),
                'source': str(cast['source']), 'clean': True, 'utc': float(utc)}
    if pending is not None:
        source, plan = pending
        return {'running': True, 'state': 'recovery pending', 'plan': int(plan),
                'source': str(source), 'clean': False, 'utc': float(utc)}
    return {'running': cast['state'] in RUNNING, 'state': str(cast['state']),
            'plan': int(cast['plan']), 'source': str(cast['source']), 'clean': False,
            'utc': float(utc)}


def plan_to_resume(state):
    """
    Return ``(source, plan)`` of the plan a stored planner state says was cut short, or None.

    Raises
    ------
    ValueError
        With the reason, when the state is malformed.

    """
    running, clean = _flag(state, 'running'), _flag(state, 'clean')
    plan, source = state.get('plan'), state.get('source')
    if isinstance(plan, bool) or not isinstance(plan, int) or plan < 0:
        raise ValueError(f'plan is {plan!r:.40}, not a plan number')
    if not isinstance(source, str):
        raise ValueError(f'source is {source!r:.40}, not text')
    if state.get('state') not in RUNNING + (WAITING, DONE, 'recovery pending'):
        raise ValueError(f'state is {state.get("state")!r:.40}, not a cast state')
    return (source, plan) if running and not clean else None


def recovery_source(action, source, plan):
    """Return the source of the recovery plan after ``source`` (plan number ``plan``)."""
    old = source if len(source) <= MAX_OLD_SOURCE else source[:MAX_OLD_SOURCE - 3] + '...'
    return f'{RECOVERY} ({action}): the stack stopped during {old} (plan {plan})'


def recovery_plan(settings, depth, max_speed, max_accel):
    """
    Return the cast plan of the restart recovery from ``depth`` (m, where the payload is).

    Parameters
    ----------
    settings : RestartSettings
        ``hold``: stay at ``depth``; ``surface``: one move to 0 m whose peak speed is
        ``restart_speed`` (a cubic from rest peaks at 1.5 times its mean speed), or slower
        when the planning limits ask it.
    depth : float
        Where the payload is, m (a depth above the surface counts as 0).
    max_speed : float
        The planning speed limit, m/s.
    max_accel : float
        The planning acceleration limit, m/s^2.

    """
    depth = max(float(depth), 0.0)
    if settings.restart_action == HOLD or depth == 0.0:
        return move_plan(depth, depth)
    move_time = max(1.5 * depth / settings.restart_speed,
                    minimum_move_time(depth, max_speed, max_accel))
    return move_plan(depth, 0.0, move_time=move_time)


__all__ = ['CHECKED', 'CHECKING', 'CLEAN', 'CROSS_CHECK_TOLERANCE', 'CableOutDecision',
           'CableOutRestart', 'FIRST', 'HOLD', 'RECOVERY', 'RUNNING', 'RestartSettings',
           'SURFACE', 'SURFACED', 'SURFACE_TOLERANCE', 'UNKNOWN', 'WRITE_PERIOD',
           'cable_uncertainty', 'parse_stepper_state', 'plan_to_resume', 'planner_state',
           'recovery_plan', 'recovery_source', 'stepper_state', 'stored_tare', 'write_due']
