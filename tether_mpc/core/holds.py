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
Holds as they happen: the depth heard in each, when it settled, and the ``hold_event`` message.

The planner follows its plan with a :class:`HoldMonitor`: it feeds it the measured depth
(m, positive down) during every hold, and the monitor gives back a "settled" event when a hold
"until settled" settles (:class:`SettleDetector`) and a "hold" event when any hold with
``hold_time`` > 0 ends, with the depth statistics of the hold (:class:`HoldStatistics`).

The monitor's times are steady time (``time.monotonic()``, s); :func:`hold_event_text` turns a
record into the ``hold_event`` message (std_msgs/String, JSON), its times in UTC (s since the
Unix epoch) by the wall clock at publishing. Fields:

- ``event``: ``hold`` (a hold ended) or ``settled`` (a hold "until settled" settled);
- ``plan`` (the planner's plan number, from 1), ``segment`` (from 1), ``source`` (text, what
  started the plan), ``target_depth`` (m);
- ``start``, ``end`` (UTC s: when the hold began and ended; ``end`` null in a "settled"
  event), ``settled`` (UTC s when the depth settled, or null), ``settle`` (whether the segment
  asked to settle);
- ``ended``: ``time`` (its hold time ran out), ``settled`` (it settled and ended early) or
  ``interrupted`` (a new plan or a safety pause cut it); null in a "settled" event;
- ``samples`` (depth readings heard in the hold), ``mean_depth``, ``std_depth`` (population
  standard deviation), ``min_depth``, ``max_depth`` (m, null when ``samples`` is 0);
- ``time``: steady time of publishing, s.

Every reader takes it through :func:`parse_hold_event`, which refuses anything malformed with a
ValueError and a short reason.
"""

import json
import math

from .json_text import json_object
from .trajectory import HOLDING
from .trajectory import MOVING

HOLD = 'hold'
SETTLED = 'settled'
EVENTS = (HOLD, SETTLED)
TIME = 'time'
INTERRUPTED = 'interrupted'
ENDINGS = (TIME, SETTLED, INTERRUPTED)
# A real event is about 450 characters; anything far longer is not ours.
MAX_TEXT_LENGTH = 4096
MAX_SOURCE_LENGTH = 200
# s: a longer silence of the depth restarts a settle window (no reading is no evidence).
MAX_SAMPLE_GAP = 1.0
# s: the planner hears the depth from this long before a hold begins (for the sensor's
# publisher to match its subscription in time), and counts it from the hold's start.
HOLD_LISTEN_LEAD = 1.0
DEPTH_FIELDS = ('mean_depth', 'std_depth', 'min_depth', 'max_depth')
FIELDS = ('event', 'plan', 'segment', 'source', 'target_depth', 'start', 'end', 'settled',
          'settle', 'ended', 'samples') + DEPTH_FIELDS + ('time',)
# m: rounding allowed between the mean and the extremes.
_SLACK = 1e-9


class HoldStatistics:
    """Count, mean, standard deviation, minimum and maximum of depths (m), one at a time."""

    def __init__(self):
        self.count = 0
        self._mean = 0.0
        self._squares = 0.0
        self.min = None
        self.max = None

    def add(self, depth):
        """Take one depth reading, m (Welford's update: no loss of precision at depth)."""
        depth = float(depth)
        self.count += 1
        delta = depth - self._mean
        self._mean += delta / self.count
        self._squares += delta * (depth - self._mean)
        self.min = depth if self.min is None else min(self.min, depth)
        self.max = depth if self.max is None else max(self.max, depth)

    @property
    def mean(self):
        """Return the mean depth, m; None before the first reading."""
        return self._mean if self.count else None

    @property
    def std(self):
        """Return the population standard deviation of the depth, m (None: no reading)."""
        return math.sqrt(max(self._squares, 0.0) / self.count) if self.count else None

    def summary(self):
        """Return ``samples``, ``mean_depth``, ``std_depth``, ``min_depth``, ``max_depth``."""
        return {'samples': self.count, 'mean_depth': self.mean, 'std_depth': self.std,
                'min_depth': self.min, 'max_depth': self.max}


class SettleDetector:
    """
    Whether the depth has stayed within a tolerance of a target for a time.

    Parameters
    ----------
    target : float
        The hold's depth, m.
    tolerance : float
        Largest distance from ``target`` that counts as settled, m.
    duration : float
        How long every reading must stay within ``tolerance``, s.
    max_gap : float, optional
        A longer time between two readings starts the window again, s.

    """

    def __init__(self, target, tolerance, duration, max_gap=MAX_SAMPLE_GAP):
        self.target = float(target)
        self.tolerance = float(tolerance)
        self.duration = float(duration)
        self.max_gap = float(max_gap)
        self.since = None  # time of the first reading of the current run within tolerance
        self._last = None
        self.settled_at = None

    def add(self, t, depth):
        """Take the reading ``depth`` (m) at ``t`` (s); return True once settled (it stays)."""
        if self.settled_at is not None:
            return True
        gap = self._last is not None and t - self._last > self.max_gap
        self._last = t
        if not abs(depth - self.target) <= self.tolerance:  # NaN is never within it
            self.since = None
            return False
        if self.since is None or gap:
            self.since = t
        if t - self.since >= self.duration:
            self.settled_at = t
            return True
        return False


class _Hold:
    """One hold under way: its segment, the depths heard in it, its settle detector."""

    def __init__(self, plan, number, source, segment):
        self.plan = plan
        self.segment = number
        self.source = source
        self.target_depth = segment.depth
        self.start = segment.hold_start
        self.settle = segment.settle is not None
        self.statistics = HoldStatistics()
        self.detector = SettleDetector(segment.depth, *segment.settle) if self.settle else None

    def record(self, event, end, ended):
        settled = None if self.detector is None else self.detector.settled_at
        record = {'event': event, 'plan': self.plan, 'segment': self.segment,
                  'source': self.source, 'target_depth': self.target_depth,
                  'start': self.start, 'end': end, 'settled': settled, 'settle': self.settle,
                  'ended': ended}
        record.update(self.statistics.summary())
        return record


def hears_depth(trajectory, t, lead=HOLD_LISTEN_LEAD):
    """
    Return whether the planner needs the depth at ``t``: in a hold, or within ``lead`` s of one.

    Only holds with ``hold_time`` > 0 count; moves and zero holds need no depth.
    """
    phase, number = trajectory.phase(t)
    if phase not in (MOVING, HOLDING):
        return False
    segment = trajectory.segments[number - 1]
    return segment.hold_time > 0.0 and segment.hold_start - t <= lead


class HoldMonitor:
    """
    Follows a running plan's holds and reports each (steady times; see the module).

    Call :meth:`follow` with the trajectory at every tick, :meth:`sample` with each depth
    reading, and :meth:`finish` before the plan is replaced or paused.
    """

    def __init__(self):
        self.hold = None
        self._trajectory = None
        self._plan = None
        self._source = ''
        self._next = 0  # index of the first segment whose hold is not reported yet

    def follow(self, trajectory, plan, source, now):
        """
        Follow ``trajectory`` (plan number ``plan``) to ``now``; return the holds that ended.

        The same plan re-timed (:meth:`Trajectory.end_hold`) keeps its hold under way. A
        hold passed over between two calls is still reported, with no samples.

        Returns
        -------
        list of dict
            A "hold" record for each hold that ended by ``now``, in order.

        """
        events = []
        if trajectory is not self._trajectory:
            if plan != self._plan:
                ended = self.interrupt(now)
                events += [ended] if ended else []
                self._next = 0
            self._trajectory, self._plan, self._source = trajectory, plan, source
        segments = trajectory.segments
        while self._next < len(segments) and segments[self._next].end_time <= now:
            segment = segments[self._next]
            number = self._next + 1
            hold = self.hold if self.hold is not None and self.hold.segment == number else None
            if hold is None and segment.hold_time > 0.0:
                hold = _Hold(plan, number, source, segment)  # passed over between two calls
            if hold is not None:
                settled = segment.settled and hold.detector is not None and (
                    hold.detector.settled_at is not None)
                events.append(hold.record(HOLD, segment.end_time, SETTLED if settled else TIME))
            self.hold = None
            self._next += 1
        if self.hold is None and self._next < len(segments):
            segment = segments[self._next]
            if segment.hold_time > 0.0 and segment.hold_start <= now:
                self.hold = _Hold(plan, self._next + 1, source, segment)
        return events

    def sample(self, now, depth):
        """
        Take a depth reading (m) at ``now`` (s) for the hold under way, if any.

        Returns
        -------
        dict or None
            A "settled" record the moment a hold "until settled" settles, else None.

        """
        hold = self.hold
        if hold is None or now < hold.start:
            return None
        if now >= self._trajectory.segments[hold.segment - 1].end_time:
            return None  # past its end: the next call of follow reports it
        hold.statistics.add(depth)
        if hold.detector is None or hold.detector.settled_at is not None:
            return None
        if hold.detector.add(now, depth):
            return hold.record(SETTLED, None, None)
        return None

    def finish(self, trajectory, plan, source, now):
        """
        Follow the plan to ``now``, then end the hold under way (a new plan or a pause).

        Returns
        -------
        list of dict
            The "hold" records of the holds that ended by ``now``, then that of the hold cut
            short (``ended`` ``interrupted``), if any.

        """
        events = []
        if self._trajectory is not None and plan == self._plan:
            events = self.follow(trajectory, plan, source, now)
        ended = self.interrupt(now)
        return events + ([ended] if ended is not None else [])

    def interrupt(self, now):
        """End the hold under way at ``now`` (a new plan or a pause); return its record or None."""
        hold, self.hold = self.hold, None
        self._trajectory, self._plan = None, None
        return None if hold is None else hold.record(HOLD, now, INTERRUPTED)


def hold_event(record, now, wall_offset):
    """
    Return the ``hold_event`` message (a dict) of a monitor's ``record``.

    Parameters
    ----------
    record : dict
        From :class:`HoldMonitor`: its times steady, s.
    now : float
        Steady time of publishing, s.
    wall_offset : float
        UTC minus steady time at publishing, s (``time.time() - time.monotonic()``).

    Returns
    -------
    dict
        The message's fields, checked (see :func:`check_hold_event`).

    """
    event = dict(record)
    for key in ('start', 'end', 'settled'):
        if event.get(key) is not None:
            event[key] = float(event[key]) + wall_offset
    event['source'] = str(event.get('source', ''))[:MAX_SOURCE_LENGTH]
    event['time'] = float(now)
    return check_hold_event(event)


def redated(event, shift):
    """
    Return a hold event with its UTC times moved by ``shift`` s (the trusted time's, see below).

    The planner turns steady time into UTC by the wall clock when it publishes; a reader whose
    trusted time differs from the wall clock by ``shift`` (trusted minus wall, now) dates the
    hold by the trusted time instead: a hold made before the clock was trusted lands in the
    day it really happened, not the one a wrong clock said.
    """
    moved = dict(event)
    for key in ('start', 'end', 'settled'):
        if moved.get(key) is not None:
            moved[key] = float(moved[key]) + shift
    return moved


def dated_by_start(event, wall_offset, utc_at):
    """
    Return a hold event dated by the trusted time of its start (the day of its bag).

    Parameters
    ----------
    event : dict
        A ``hold`` event, its UTC times from the wall clock when published (:func:`hold_event`).
    wall_offset : float
        UTC minus steady time of that wall clock (``time.time() - time.monotonic()``), s.
    utc_at : callable
        Steady time (s) to the trusted UTC time acted on then, or None
        (:meth:`tether_mpc.core.clock_trust.TrustedTime.utc_at`).

    Returns
    -------
    dict
        ``event`` with its start, end and settled times moved alike (its durations kept) so
        that its start is the trusted time of then: a hold that started at 23:59:50 and ended
        after a +600 s step of the clock is of that day, as the bag it was recorded in. The
        event itself when no trusted time is known or it differs by under 1 s.

    """
    start = float(event['start'])
    trusted = utc_at(start - wall_offset)
    if trusted is None or abs(trusted - start) <= 1.0:
        return event
    return redated(event, trusted - start)


def hold_event_text(record, now, wall_offset):
    """Return the JSON text of :func:`hold_event`."""
    return json.dumps(hold_event(record, now, wall_offset), allow_nan=False)


def _number(event, name, optional=False):
    value = event.get(name)
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} must be a number{" or null" if optional else ""}, got '
                         f'{value!r:.40}')
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return float(value)


def _count(event, name, low):
    value = event.get(name)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f'{name} must be a whole number >= {low}, got {value!r:.40}')
    return value


def check_hold_event(event):
    """
    Check a hold event (a dict, its times UTC) and return it with exactly :data:`FIELDS`.

    Raises
    ------
    ValueError
        With a short reason, if any field is missing, of the wrong kind or inconsistent.

    """
    if not isinstance(event, dict):
        raise ValueError('hold event must be a JSON object')
    kind = event.get('event')
    if kind not in EVENTS:
        raise ValueError(f'unknown hold event {kind!r:.40} (known: {", ".join(EVENTS)})')
    result = {'event': kind, 'plan': _count(event, 'plan', 1),
              'segment': _count(event, 'segment', 1)}
    source = event.get('source')
    if not isinstance(source, str) or len(source) > MAX_SOURCE_LENGTH:
        raise ValueError(f'source must be text of at most {MAX_SOURCE_LENGTH} characters')
    result['source'] = source
    result['target_depth'] = _number(event, 'target_depth')
    result['start'] = _number(event, 'start')
    result['end'] = _number(event, 'end', optional=kind == SETTLED)
    result['settled'] = _number(event, 'settled', optional=True)
    settle = event.get('settle')
    if not isinstance(settle, bool):
        raise ValueError(f'settle must be true or false, got {settle!r:.40}')
    result['settle'] = settle
    ended = event.get('ended')
    if kind == HOLD and ended not in ENDINGS:
        raise ValueError(f'ended must be one of {", ".join(ENDINGS)}, got {ended!r:.40}')
    if kind == SETTLED and ended is not None:
        raise ValueError(f'a settled event has not ended: ended must be null, got {ended!r:.40}')
    result['ended'] = ended
    if kind == SETTLED:
        if result['end'] is not None:
            raise ValueError('a settled event has not ended: end must be null')
        if result['settled'] is None:
            raise ValueError('a settled event needs its settled time')
    if result['end'] is not None and result['end'] < result['start']:
        raise ValueError('the hold ends before it starts')
    if result['settled'] is not None:
        if not settle:
            raise ValueError('settled is given for a hold that did not ask to settle')
        if result['settled'] < result['start'] or (result['end'] is not None
                                                   and result['settled'] > result['end']):
            raise ValueError('settled must lie within the hold (start .. end)')
    if ended == SETTLED and result['settled'] is None:
        raise ValueError('a hold that ended settled needs its settled time')
    result['samples'] = _count(event, 'samples', 0)
    for name in DEPTH_FIELDS:
        result[name] = _number(event, name, optional=True)
    given = [result[name] is not None for name in DEPTH_FIELDS]
    if any(given) != bool(result['samples']) or any(given) != all(given):
        raise ValueError('mean, std, min and max depth are given exactly when there are samples')
    if result['samples']:
        if result['std_depth'] < 0.0:
            raise ValueError('std_depth must not be negative')
        if not (result['min_depth'] - _SLACK <= result['mean_depth']
                <= result['max_depth'] + _SLACK):
            raise ValueError('min_depth <= mean_depth <= max_depth does not hold')
    result['time'] = _number(event, 'time')
    return result


def parse_hold_event(text):
    """
    Check a received ``hold_event`` message and return it as a plain dict.

    Parameters
    ----------
    text : str
        The message's data.

    Returns
    -------
    dict
        The fields listed in the module's description; unknown fields are left out.

    Raises
    ------
    ValueError
        With a short reason, if the text is not a well-formed hold event.

    """
    return check_hold_event(json_object(text, 'hold event', MAX_TEXT_LENGTH))
