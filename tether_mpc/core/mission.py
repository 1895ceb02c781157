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
Missions: which cast plans run when, unattended, and what happens when one fails.

:func:`parse_mission` checks a mission (the parsed YAML, casts inline) and returns a
:class:`Mission`; a refusal is a :class:`MissionError` that names where, as a key path
(``casts[2].plan: segment 1: depth ...``), which the file loader (``tether_mpc.io.missions``)
turns into the line of the file. :class:`MissionRunner` runs one: a pure scheduler stepped with
the UTC time and what the stack says (:class:`Inputs`), returning what to send. It keeps its
progress as a plain dict (:meth:`MissionRunner.progress`) that survives a restart: a slot runs
at most once (plus the one retry ``retry_once`` allows), slots whose time has passed are never
run late, and the cast that was running when the process died is recorded ``interrupted``.

Wall-clock UTC (s since the Unix epoch) is used for the schedule only; answer timeouts and
time limits run on steady time (``Inputs.steady``, s). The UTC time stepped with is the trusted
time of :mod:`tether_mpc.core.clock_trust`, and it may prove wrong later: a clock that goes back
by more than ``max_jump`` (while running, or across a restart) moves the schedule back to the
slot it now says is due. What ran is kept by slot (``ran``: done, failed, skipped or
interrupted, never run again; each record names the boot and steady time it ran at); slots
recorded ``missed`` by the wrong clock are due again (``missed``, their counts taken back),
and a mission the wrong clock ended ``done`` runs on. While the time is not trusted
(``Inputs.trusted`` False: planned from a lower bound) the mission never ends.
"""

from dataclasses import dataclass
from dataclasses import field
import datetime
import hashlib
import json
import math
import re

from .cast_state import RESUMED
from .settings import DepthEnvelope
from .settings import quote
from .settings import setting
from .settings import Settings
from .settings import WinchLimits
from .trajectory import CastPlanError
from .trajectory import DONE
from .trajectory import MAX_DURATION
from .trajectory import minimum_move_time
from .trajectory import Trajectory
from .trajectory import TrajectorySettings
from .trajectory import WAITING

MISSION_KEYS = ('name', 'start', 'interval', 'count', 'until', 'times', 'casts', 'time_limit',
                'on_failure', 'start_window', 'quiet', 'tare_before_cast')
CAST_KEYS = ('plan', 'file', 'time_limit')
ON_FAILURE = ('retry_once', 'skip', 'surface_and_stop')
# Bounds, so that no mission can stall the node or fill its state file.
MAX_CASTS = 100
MAX_TIMES = 10000
MAX_COUNT = 10_000_000
MAX_QUIET = 24
MAX_NAME = 80
MIN_INTERVAL = 1.0  # s
MAX_INTERVAL = 366 * 86400.0  # s
MAX_START_WINDOW = 86400.0  # s
DEFAULT_START_WINDOW = 60.0  # s
# The default time limit of a cast: its plan, a lead-in from the deepest point, and a margin.
TIME_LIMIT_MARGIN = 30.0  # s, at least
TIME_LIMIT_FRACTION = 0.25  # of the plan's duration, if more
# How long the planner (and the depth sensor, for a tare) has to answer, steady s.
ANSWER_TIMEOUT = 10.0
TARE_TIMEOUT = 10.0
# Results kept one by one in the progress (the counts keep them all).
RECENT = 20
# Ranges of slots kept by kind (ran, missed): beyond this the oldest are merged (ran: never
# rerun) or dropped (missed: not due again after a clock goes back).
MAX_RANGES = 100
# Clock events kept in the progress.
CLOCK_EVENTS = 10
# Casts kept with their boot and steady time, to be placed again when the clock goes back.
MAX_RUNS = 200
# How far the latest UTC time seen may move before it is kept again, s.
KEEP_SEEN = 600.0
DEFAULT_MAX_JUMP = 60.0  # s
ALL_HAD_TURN = 'every slot has had its turn'
# Slot results.
DONE_RESULT = 'done'
FAILED = 'failed'
MISSED = 'missed'
SKIPPED = 'skipped'
INTERRUPTED = 'interrupted'
RESULTS = (DONE_RESULT, FAILED, MISSED, SKIPPED, INTERRUPTED)
# Mission states.
IDLE = 'idle'
WAITING_STATE = 'waiting'
RUNNING = 'running'
STOPPING = 'stopping'
FINISHED = 'done'
STOPPED = 'stopped'
MISSION_STATES = (IDLE, WAITING_STATE, RUNNING, STOPPING, FINISHED, STOPPED)
PLANNER = 'trajectory_publisher'
SENSOR = 'depth_sensor'
_CLOCK = re.compile(r'^([01]?[0-9]|2[0-3]):([0-5][0-9])$')


@dataclass(frozen=True)
class MissionSettings(Settings):
    """What the mission node runs at start, where it writes the daily hold files, its tick."""

    mission_file: str = setting(
        '', '', 'Mission YAML file run at start (casts inline or as files relative to it); '
        'empty: idle until a mission comes on the mission topic')
    data_dir: str = setting(
        '', '', 'Folder of the daily hold files (<data_dir>/<YYYY-MM-DD>/holds.csv, holds.nc) '
        'written from hold_event; empty: none are written')
    check_period: float = setting(
        0.1, 's', 'How often the mission checks its schedule and the stack (a cast starts '
        'within this of its time)', low=0.01, high=1.0)


class MissionError(ValueError):
    """
    A mission that cannot be run; ``path`` is where (a tuple of keys and list indices).

    ``str(error)`` reads ``casts[2].plan: segment 1: ...``; ``reason`` is the part after where.
    """

    def __init__(self, path, reason=None, where=None):
        if reason is None:  # MissionError(text): nowhere in particular (the YAML loader's)
            path, reason = (), path
        self.path = tuple(path)
        self.reason = reason
        where = key_path(self.path) if where is None else where
        super().__init__(f'{where}: {reason}' if where else reason)


def key_path(path):
    """Return a key path as text: ``casts[2].plan``."""
    text = ''
    for key in path:
        text += f'[{key}]' if isinstance(key, int) else (f'.{key}' if text else str(key))
    return text


def utc_seconds(value, path):
    """
    Return a UTC time (ISO 8601 text ending in Z or +00:00, or a datetime) in s since the epoch.

    Raises
    ------
    MissionError
        For anything else, a time without its zone among them.

    """
    if isinstance(value, datetime.datetime):
        moment = value
    elif isinstance(value, str) and len(value) <= 40:
        try:
            moment = datetime.datetime.fromisoformat(value.strip())
        except ValueError:
            raise MissionError(path, f'{quote(value)} is not an ISO 8601 UTC time like '
                               '"2026-12-14T06:00:00Z"') from None
    else:
        raise MissionError(path, f'expected a UTC time like "2026-12-14T06:00:00Z", got '
                           f'{quote(value)}')
    offset = moment.utcoffset()
    if offset is None or offset != datetime.timedelta(0):
        raise MissionError(path, f'{quote(str(value))} must be UTC: end it with Z (or +00:00)')
    return moment.timestamp()


def utc_text(seconds):
    """Return UTC ``seconds`` since the epoch as ISO 8601 text ending in Z."""
    moment = datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc)
    text = moment.isoformat(timespec='milliseconds' if seconds % 1 else 'seconds')
    return text.replace('+00:00', 'Z')


def _number(value, path, low, high, unit='s'):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionError(path, f'expected a number, got {quote(value)}')
    try:
        number = float(value)
    except OverflowError:
        raise MissionError(path, f'{quote(value)} is too large a number') from None
    if not (math.isfinite(number) and low <= number <= high):
        raise MissionError(path, f'{quote(value)} {unit} is outside {low:g} .. {high:g} {unit}')
    return number


def _clock(value, path):
    """Return minutes of the day of a "HH:MM" text (UTC)."""
    if isinstance(value, int) and not isinstance(value, bool):
        raise MissionError(path, 'write the time in quotes, "HH:MM" (YAML reads 22:00 '
                           'unquoted as a number)')
    match = _CLOCK.match(value) if isinstance(value, str) else None
    if match is None:
        raise MissionError(path, f'expected a UTC time of day "HH:MM", got {quote(value)}')
    return int(match.group(1)) * 60 + int(match.group(2))


def _plan_error_path(path, error):
    """Return the key path of a cast plan's error: its segment when the message names one."""
    match = re.match(r'segment (\d+):', str(error))
    if match:
        return (*path, 'segments', int(match.group(1)) - 1)
    return path


def default_time_limit(trajectory):
    """
    Return a cast's default time limit, s: its plan, a lead-in from the deepest point, a margin.

    The planner leads a plan in from wherever the payload is, so the lead-in counted is the
    longest there can be: from ``max_depth`` to the plan's start depth.
    """
    first = trajectory.segments[0].start_depth
    lead = minimum_move_time(trajectory.envelope.max_depth - first, trajectory.max_speed,
                             trajectory.max_accel)
    duration = trajectory.duration
    return duration + lead + max(TIME_LIMIT_MARGIN, TIME_LIMIT_FRACTION * duration)


def _settings(settings):
    chosen = {WinchLimits: WinchLimits(), DepthEnvelope: DepthEnvelope(),
              TrajectorySettings: TrajectorySettings()}
    chosen.update({cls: value for cls, value in (settings or {}).items() if cls in chosen})
    return chosen


@dataclass(frozen=True)
class Mission:
    """
    A checked mission.

    Attributes
    ----------
    name : str
        Its name.
    casts : tuple of dict
        The cast plans, used in turn (slot k runs ``casts[k % len(casts)]``).
    texts : tuple of str
        Each plan's text as sent on ``cast_plan`` (JSON, which the planner reads as YAML).
    time_limits : tuple of float
        Each cast's time limit, s.
    start, interval : float or None
        First slot, UTC s since the epoch, and s between slots (or None, with ``times``).
    count : int or None
        How many slots (None: as many as ``until`` allows, or no end).
    until : float or None
        No slot after this, UTC s.
    times : tuple of float
        The slots' UTC times when given as a list.
    on_failure : str
        ``retry_once``, ``skip`` or ``surface_and_stop``.
    start_window : float
        s after its time a slot may still start.
    quiet : tuple of (int, int)
        Daily UTC periods without a cast start, minutes of the day (from, to; may wrap).
    tare_before_cast : bool
        Send ``tare`` before each cast.
    data : dict
        The mission as checked, JSON-able (times as UTC text): what is kept and hashed.
    digest : str
        Its short hash (SHA-256 of ``data``).

    """

    name: str
    casts: tuple
    texts: tuple
    time_limits: tuple
    start: float = None
    interval: float = None
    count: int = None
    until: float = None
    times: tuple = ()
    on_failure: str = 'skip'
    start_window: float = DEFAULT_START_WINDOW
    quiet: tuple = ()
    tare_before_cast: bool = False
    data: dict = field(default_factory=dict, compare=False)
    digest: str = ''

    @property
    def slots(self):
        """Return how many slots the mission has (None: no end)."""
        if self.times:
            return len(self.times)
        if self.count is not None:
            return self.count
        if self.until is not None:
            return int(math.floor((self.until - self.start) / self.interval + 1e-9)) + 1
        return None

    def slot_time(self, index):
        """Return slot ``index``'s UTC time (s), or None past the last slot."""
        total = self.slots
        if index < 0 or (total is not None and index >= total):
            return None
        return self.times[index] if self.times else self.start + index * self.interval

    def first_slot_after(self, moment):
        """Return the first slot index whose time is at or after ``moment`` (UTC s)."""
        if self.times:
            return next((i for i, t in enumerate(self.times) if t >= moment), len(self.times))
        return max(0, int(math.ceil((moment - self.start) / self.interval - 1e-9)))

    def nearest_slot(self, moment):
        """Return the slot index whose time is nearest ``moment`` (UTC s), within the slots."""
        if self.times:
            after = self.first_slot_after(moment)
            near = [i for i in (after - 1, after) if 0 <= i < len(self.times)]
            return min(near, key=lambda i: abs(self.times[i] - moment))
        index = max(0, int(math.floor((moment - self.start) / self.interval + 0.5)))
        total = self.slots
        return index if total is None else min(index, total - 1)

    def quiet_period(self, moment):
        """Return the quiet period ``moment`` (UTC s) is in, as "HH:MM-HH:MM", or None."""
        minute = (moment % 86400.0) / 60.0
        for low, high in self.quiet:
            inside = low <= minute < high if low < high else (minute >= low or minute < high)
            if inside:
                return f'{low // 60:02d}:{low % 60:02d}-{high // 60:02d}:{high % 60:02d}'
        return None


def parse_mission(data, settings=None):
    """
    Check a mission (a dict, the parsed YAML with its casts inline); return a :class:`Mission`.

    Parameters
    ----------
    data : dict
        The mission (format: the README's "Missions").
    settings : dict, optional
        ``{class: instance}`` with the ``WinchLimits``, ``DepthEnvelope`` and
        ``TrajectorySettings`` each plan is checked with (defaults otherwise).

    Raises
    ------
    MissionError
        Naming where (a key path) and why.

    """
    settings = _settings(settings)
    if not isinstance(data, dict):
        raise MissionError((), f'a mission must be a mapping, got {quote(data)}')
    unknown = sorted((str(key) for key in data if key not in MISSION_KEYS))
    if unknown:
        raise MissionError((unknown[0],), f'unknown key (allowed: {", ".join(MISSION_KEYS)})')
    name = data.get('name', 'mission')
    if not isinstance(name, str) or not 0 < len(name) <= MAX_NAME:
        raise MissionError(('name',), f'expected text of 1 to {MAX_NAME} characters, got '
                           f'{quote(name)}')
    fields = {'name': name}
    out = {'name': name}
    if 'times' in data:
        for key in ('start', 'interval', 'count', 'until'):
            if key in data:
                raise MissionError((key,), 'give either times or start and interval, not both')
        times = data['times']
        if not isinstance(times, list) or not 0 < len(times) <= MAX_TIMES:
            raise MissionError(('times',), f'expected a list of 1 to {MAX_TIMES} UTC times')
        seconds = [utc_seconds(value, ('times', i)) for i, value in enumerate(times)]
        for i in range(1, len(seconds)):
            if seconds[i] <= seconds[i - 1]:
                raise MissionError(('times', i), 'times must be in order, each after the one '
                                   'before')
        fields['times'] = tuple(seconds)
        out['times'] = [utc_text(t) for t in seconds]
    else:
        for key in ('start', 'interval'):
            if key not in data:
                raise MissionError((), f'{key} is missing (give start and interval, or times)')
        fields['start'] = utc_seconds(data['start'], ('start',))
        fields['interval'] = _number(data['interval'], ('interval',), MIN_INTERVAL,
                                     MAX_INTERVAL)
        out['start'] = utc_text(fields['start'])
        out['interval'] = fields['interval']
        if 'count' in data and 'until' in data:
            raise MissionError(('until',), 'give count or until, not both')
        if 'count' in data:
            count = data['count']
            if isinstance(count, bool) or not isinstance(count, int) or not (
                    1 <= count <= MAX_COUNT):
                raise MissionError(('count',), f'expected a whole number 1 .. {MAX_COUNT}, got '
                                   f'{quote(count)}')
            fields['count'] = out['count'] = count
        if 'until' in data:
            until = utc_seconds(data['until'], ('until',))
            if until < fields['start']:
                raise MissionError(('until',), 'is before start')
            fields['until'] = until
            out['until'] = utc_text(until)
    window = _number(data.get('start_window', DEFAULT_START_WINDOW), ('start_window',), 0.0,
                     MAX_START_WINDOW)
    fields['start_window'] = out['start_window'] = window
    on_failure = data.get('on_failure', 'skip')
    if on_failure not in ON_FAILURE:
        raise MissionError(('on_failure',), f'{quote(on_failure)} is not one of '
                           f'{", ".join(ON_FAILURE)}')
    fields['on_failure'] = out['on_failure'] = on_failure
    tare = data.get('tare_before_cast', False)
    if not isinstance(tare, bool):
        raise MissionError(('tare_before_cast',), f'expected true or false, got {quote(tare)}')
    fields['tare_before_cast'] = out['tare_before_cast'] = tare
    fields['quiet'], out['quiet'] = _quiet(data.get('quiet', []))
    limit = None
    if data.get('time_limit') is not None:
        limit = _number(data['time_limit'], ('time_limit',), 1.0, MAX_DURATION)
        out['time_limit'] = limit
    casts, texts, limits, out['casts'] = _casts(data.get('casts'), settings, limit)
    fields.update(casts=casts, texts=texts, time_limits=limits)
    digest = hashlib.sha256(json.dumps(out, sort_keys=True).encode()).hexdigest()[:16]
    return Mission(**fields, data=out, digest=digest)


def _quiet(quiet):
    if not isinstance(quiet, list) or len(quiet) > MAX_QUIET:
        raise MissionError(('quiet',), f'expected a list of at most {MAX_QUIET} '
                           '{from: "HH:MM", to: "HH:MM"}')
    periods, kept = [], []
    for index, period in enumerate(quiet):
        where = ('quiet', index)
        if not isinstance(period, dict) or set(period) != {'from', 'to'}:
            raise MissionError(where, 'expected {from: "HH:MM", to: "HH:MM"} (UTC)')
        low = _clock(period['from'], (*where, 'from'))
        high = _clock(period['to'], (*where, 'to'))
        if low == high:
            raise MissionError(where, 'from and to are the same time: a quiet period needs a '
                               'length')
        periods.append((low, high))
        kept.append({'from': f'{low // 60:02d}:{low % 60:02d}',
                     'to': f'{high // 60:02d}:{high % 60:02d}'})
    return tuple(periods), kept


def _casts(casts, settings, limit):
    if not isinstance(casts, list) or not 0 < len(casts) <= MAX_CASTS:
        raise MissionError(('casts',), f'expected a list of 1 to {MAX_CASTS} casts, each '
                           '{plan: {...}} (or {file: ...} in a file)')
    plans, texts, limits, kept = [], [], [], []
    for index, cast in enumerate(casts):
        where = ('casts', index)
        if not isinstance(cast, dict):
            raise MissionError(where, 'expected {plan: {start_depth: ..., segments: [...]}}')
        unknown = sorted(str(key) for key in cast if key not in CAST_KEYS)
        if unknown:
            raise MissionError((*where, unknown[0]), 'unknown key (allowed: plan, time_limit; '
                               'file in a mission file)')
        if 'file' in cast:
            raise MissionError((*where, 'file'), 'a cast file must be inlined by the mission '
                               'loader (the mission topic takes inline plans only)')
        if 'plan' not in cast:
            raise MissionError(where, 'plan is missing')
        plan = cast['plan']
        try:
            trajectory = Trajectory.from_settings(plan, settings)
            text = json.dumps(plan, sort_keys=True, allow_nan=False)
        except CastPlanError as error:
            raise MissionError(_plan_error_path((*where, 'plan'), error), str(error),
                               key_path((*where, 'plan'))) from None
        except (ValueError, TypeError, ArithmeticError, RecursionError) as error:
            raise MissionError((*where, 'plan'), f'not a cast plan: {str(error)[:200]}') \
                from None
        own = cast.get('time_limit', limit)
        entry = {'plan': json.loads(text)}
        if 'time_limit' in cast:
            own = _number(cast['time_limit'], (*where, 'time_limit'), 1.0, MAX_DURATION)
            entry['time_limit'] = own
        limits.append(own if own is not None else default_time_limit(trajectory))
        plans.append(entry['plan'])
        texts.append(text)
        kept.append(entry)
    return tuple(plans), tuple(texts), tuple(limits), kept


@dataclass
class Inputs:
    """
    What the stack says, for one :meth:`MissionRunner.step`.

    Attributes
    ----------
    steady : float
        Steady time now, s (answer timeouts and time limits).
    cast_state : dict or None
        The newest cast state heard (as ``parse_cast_state`` returns it), None if none yet.
    cast_states : list of dict
        Every cast state heard since the last step, oldest first (a short plan's ``done`` is
        not lost behind the next plan's first state).
    safety : dict or None
        The newest ``winch/safety`` heard (``state``, ``latched``), None if none yet.
    answers : list of dict
        The ``command_result`` answers heard since the last step (checked JSON objects).
    planner_listening : bool
        Whether the planner is subscribed to ``cast_plan`` (a plan sent now reaches it).
    trusted : bool
        Whether the UTC time stepped with is trusted (False: a lower bound, from the last
        trusted time kept; the mission then never ends).
    boot : str
        This boot's id, kept with each record (steady time is of one boot).

    """

    steady: float
    cast_state: dict = None
    cast_states: list = field(default_factory=list)
    safety: dict = None
    answers: list = field(default_factory=list)
    planner_listening: bool = True
    trusted: bool = True
    boot: str = ''


def add_range(ranges, low, high):
    """Return ``ranges`` (sorted ``[low, high]`` slot ranges) with ``low .. high`` merged in."""
    merged = []
    for a, b in sorted([list(r) for r in ranges] + [[low, high]]):
        if merged and a <= merged[-1][1] + 1:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    return merged


def in_ranges(ranges, slot):
    """Return the range holding ``slot``, or None."""
    return next((r for r in ranges if r[0] <= slot <= r[1]), None)


def remove_slot(ranges, slot):
    """Return ``ranges`` without ``slot``."""
    kept = []
    for a, b in ranges:
        if a <= slot <= b:
            kept.extend(r for r in ([a, slot - 1], [slot + 1, b]) if r[0] <= r[1])
        else:
            kept.append([a, b])
    return kept


def cut_ranges(ranges, low):
    """Return ``ranges`` without the slots from ``low`` on, and how many slots were cut."""
    kept, cut = [], 0
    for a, b in ranges:
        if b < low:
            kept.append([a, b])
        else:
            cut += b - max(a, low) + 1
            if a < low:
                kept.append([a, low - 1])
    return kept, cut


def winch_not_ready(inputs):
    """Return why a cast cannot start now (text), or None when the winch is ready."""
    if not inputs.planner_listening:
        return 'the planner (trajectory_publisher) does not listen on cast_plan'
    if inputs.cast_state is None:
        return 'no cast_state heard from the planner yet'
    if inputs.safety is None:
        return 'no winch/safety heard from the stepper yet'
    if inputs.safety.get('latched'):
        return f'winch/safety latched ({inputs.safety.get("state")})'
    state = inputs.cast_state
    if state['state'] not in (WAITING, DONE):
        return f'a cast is under way (cast_state {state["state"]}, plan {state["plan"]}: ' \
               f'{state["source"][:60]})'
    return None


class MissionRunner:
    """
    Run a :class:`Mission`: one :meth:`step` per tick returns the actions to take.

    Parameters
    ----------
    mission : Mission
        What to run.
    now : float
        UTC s when it was taken (slots already past their start window then are not part of
        it), used only when ``progress`` is None.
    progress : dict, optional
        Progress kept from an earlier run of the same mission (:meth:`progress`). A slot that
        was running then is recorded ``interrupted`` (never run again) and the mission goes on
        at its next slot, once the winch is ready.
    max_jump : float, optional
        A UTC time this much before the latest one seen is a clock gone back (s): the
        schedule moves back to the slot due by it, slots already run skipped.

    Actions (dicts): ``{'send': 'cast_plan', 'text': ..., 'slot': k, 'attempt': n}``,
    ``{'send': 'depth_command', 'value': 0.0}``, ``{'send': 'tare'}``, and
    ``{'log': 'info' | 'warning', 'text': ...}``. ``changed`` is set whenever the progress
    changed (to be kept and published); the caller clears it.

    """

    def __init__(self, mission, now=0.0, progress=None, max_jump=DEFAULT_MAX_JUMP):
        self.mission = mission
        self.max_jump = float(max_jump)
        self.changed = True
        self._inputs = None  # the inputs of the step under way (for the records)
        self._place_runs = False  # the clock went back at start: place the casts at 1st step
        self._not_ready = None  # (slot, reason) while a due slot waits for the winch
        self._run = None  # the cast under way: steady times, plan number, what it waits for
        self._startup = []  # actions of the first step (an interrupted cast's log line)
        if progress is None:
            # No time known (None): every slot is a candidate until one is.
            first = 0 if now is None else mission.first_slot_after(now - mission.start_window)
            self.state = {'mission': mission.digest, 'name': mission.name, 'state': WAITING_STATE,
                          'next': first, 'first': first, 'running': None, 'retry': None,
                          'counts': {result: 0 for result in RESULTS}, 'retried': 0,
                          'holds': 0, 'recent': [], 'reason': '', 'stop_after_cast': False,
                          'ran': [], 'missed': [], 'runs': [], 'clock': [],
                          'seen': -1e300 if now is None else now}
        else:
            self.state = _checked_progress(progress, mission)
            if now is None:
                now = self.state['seen']
            elif now < self.state['seen'] - self.max_jump:
                self._rewind(now, self._startup, 'since the progress was kept')
                self._place_runs = True
            running = self.state['running']
            if running is not None:
                self.state['running'] = None
                self._record(running['slot'], INTERRUPTED, 'the mission node stopped during '
                             'the cast (not run again)', running['attempt'], now)
                self._startup.append({'log': 'warning', 'text': (
                    f'slot {running["slot"]} was running when the mission node stopped: '
                    'recorded interrupted, not run again; the mission goes on at its next '
                    'slot once the winch is ready')})
                if self.state['stop_after_cast']:
                    self._end(STOPPED, 'stopped after the current cast (mission_stop)')
        self._seen_kept = self.state['seen']

    # The progress kept across restarts.
    def progress(self):
        """Return the progress as a JSON-able dict (kept on disk, read back by the runner)."""
        return json.loads(json.dumps(self.state))

    def nothing_to_run(self):
        """Return why no slot of a mission just taken can ever run (text), or None."""
        if self.mission.slot_time(self.state['next']) is not None:
            return None
        last = self.mission.slot_time(self.state['next'] - 1)
        return (f'every slot of mission {self.mission.name} is past'
                + (f' (the last at {utc_text(last)}, start_window {self.mission.start_window:g}'
                   ' s)' if last is not None else '')
                + ': nothing would run; give it a start, times or until still to come')

    @property
    def finished(self):
        """Return whether the mission has ended (done or stopped)."""
        return self.state['state'] in (FINISHED, STOPPED)

    def stop(self):
        """End the mission after the current cast; return what became of it (text)."""
        if self.finished:
            return f'the mission had already ended ({self.state["state"]})'
        if self.state['running'] is not None:
            self.state['stop_after_cast'] = True
            self.state['state'] = STOPPING
            self.changed = True
            return f'stops after the current cast (slot {self.state["running"]["slot"]})'
        self._end(STOPPED, 'stopped by mission_stop')
        return 'stopped (no cast was running)'

    def note_hold(self):
        """Count one hold event written (for ``mission_state``)."""
        self.state['holds'] += 1
        self.changed = True

    def step(self, now, inputs):
        """
        Advance the mission to UTC ``now`` (s) with what the stack says; return the actions.

        Parameters
        ----------
        now : float
            UTC s since the epoch (the schedule).
        inputs : Inputs
            Steady time and the stack's state and answers.

        """
        actions, self._startup = self._startup, []
        self._inputs = inputs
        if now < self.state['seen'] - self.max_jump:
            self._rewind(now, actions, 'while running')
            self._place_runs = True
        if self._place_runs:
            self._place_runs = False
            self._place(now, inputs, actions)
        if now > self.state['seen']:
            self.state['seen'] = now
            if now - self._seen_kept > KEEP_SEEN:
                self.changed = True  # kept now and then: a restart compares with it
                self._seen_kept = now
        if self.state['running'] is not None:
            self._follow(now, inputs, actions)
        if self.state['running'] is None and not self.finished:
            if self.state['retry'] is not None:
                self._retry(now, inputs, actions)
            else:
                self._schedule(now, inputs, actions)
        return actions

    # Starting casts.
    def _schedule(self, now, inputs, actions):
        mission = self.mission
        while True:
            slot = self.state['next']
            ran = in_ranges(self.state['ran'], slot)
            if ran is not None:
                self.state['next'] = ran[1] + 1  # run before a clock went back: not again
                self.changed = True
                continue
            due = mission.slot_time(slot)
            if due is None and not inputs.trusted:
                why = 'the last slot is past by a clock not trusted yet: waiting for it'
                if self.state['state'] != WAITING_STATE or self.state['reason'] != why:
                    self.state['state'], self.state['reason'] = WAITING_STATE, why
                    self.changed = True
                return
            if due is None:
                self._end(FINISHED, ALL_HAD_TURN)
                actions.append({'log': 'info', 'text': f'mission {mission.name}: done'})
                return
            if now < due:
                if self.state['state'] != WAITING_STATE:
                    self.state['state'] = WAITING_STATE
                    self.changed = True
                return
            late = now - due
            if late > mission.start_window:
                self._pass_over(slot, now, actions)
                continue
            quiet = mission.quiet_period(now)
            if quiet is not None:
                self._decide(slot, SKIPPED, f'quiet period {quiet} UTC', 0, now, actions)
                continue
            why = winch_not_ready(inputs)
            if why is not None:
                if self._not_ready is None or self._not_ready[0] != slot:
                    actions.append({'log': 'info', 'text': f'slot {slot} is due: waiting (at '
                                    f'most {mission.start_window - late:.0f} s more) because '
                                    f'{why}'})
                self._not_ready = (slot, why)
                return
            self._begin(slot, 1, now, inputs, actions)
            return

    def _pass_over(self, slot, now, actions):
        """Record slot ``slot`` (and every later one past its window) as skipped or missed."""
        mission = self.mission
        if self._not_ready is not None and self._not_ready[0] == slot:
            self._decide(slot, SKIPPED, f'the winch was not ready within start_window '
                         f'({mission.start_window:g} s): {self._not_ready[1]}', 0, now, actions)
            return
        # Every slot whose window has passed (a long outage): missed, counted in one go.
        last = max(slot, mission.first_slot_after(now - mission.start_window) - 1)
        total = mission.slots
        if total is not None:
            last = min(last, total - 1)
        ahead = [r[0] for r in self.state['ran'] if r[0] > slot]
        if ahead:
            last = min(last, min(ahead) - 1)  # a slot that ran is never counted missed
        count = last - slot + 1
        reason = (f'its time passed {now - mission.slot_time(slot):.0f} s before the mission '
                  'node could start it (not run late)')
        if count > 1:
            reason = f'slots {slot} .. {last}: ' + reason
        self.state['counts'][MISSED] += count - 1
        self._decide(slot, MISSED, reason, 0, now, actions, last=last)

    def _begin(self, slot, attempt, now, inputs, actions):
        index = slot % len(self.mission.casts)
        self._not_ready = None
        self.state['running'] = {'slot': slot, 'attempt': attempt, 'cast': index,
                                 'started': utc_text(now), 'plan': None,
                                 'steady': inputs.steady, 'boot': inputs.boot}
        self.state['state'] = STOPPING if self.state['stop_after_cast'] else RUNNING
        self.changed = True
        self._run = {'sent': None, 'plan': None, 'resumed': None, 'tare_sent': None,
                     'limit_from': inputs.steady}
        if self.mission.tare_before_cast:
            self._run['tare_sent'] = inputs.steady
            actions.append({'send': 'tare'})
            actions.append({'log': 'info', 'text': f'slot {slot}: tare before the cast'})
            return
        self._send_plan(inputs, actions)

    def _send_plan(self, inputs, actions):
        running = self.state['running']
        self._run['sent'] = inputs.steady
        self._run['tare_sent'] = None
        actions.append({'send': 'cast_plan', 'text': self.mission.texts[running['cast']],
                        'slot': running['slot'], 'attempt': running['attempt']})
        actions.append({'log': 'info', 'text': (
            f'slot {running["slot"]}: cast {running["cast"] + 1} of {len(self.mission.casts)} '
            f'sent (attempt {running["attempt"]}, time limit '
            f'{self.mission.time_limits[running["cast"]]:g} s)')})

    def _retry(self, now, inputs, actions):
        retry = self.state['retry']
        slot = retry['slot']
        following = self.mission.slot_time(slot + 1)
        why = None
        if following is not None and now >= following:
            why = 'the next slot was due'
        elif now - retry['since'] > self.mission.start_window:
            why = (f'the winch was not ready within start_window '
                   f'({self.mission.start_window:g} s): {winch_not_ready(inputs)}')
        elif self.mission.quiet_period(now) is not None:
            why = f'quiet period {self.mission.quiet_period(now)} UTC'
        if why is not None:
            self.state['retry'] = None
            self._decide(slot, FAILED, f'{retry["reason"]}; no retry: {why}', 1, now, actions)
            return
        if winch_not_ready(inputs) is None:
            self.state['retry'] = None
            self.state['retried'] += 1
            actions.append({'log': 'warning', 'text': f'slot {slot}: retrying once '
                            f'({retry["reason"]})'})
            self._begin(slot, 2, now, inputs, actions)

    # Following the cast under way.
    def _follow(self, now, inputs, actions):
        run, running = self._run, self.state['running']
        if run['tare_sent'] is not None:
            answered = any(a.get('node') == SENSOR and a.get('command') == 'tare'
                           for a in inputs.answers)
            if answered or inputs.steady - run['tare_sent'] > TARE_TIMEOUT:
                self._send_plan(inputs, actions)
            return
        digest = _digest(self.mission.texts[running['cast']])
        for answer in inputs.answers:
            if (answer.get('node') != PLANNER or answer.get('command') != 'cast_plan'
                    or answer.get('plan_hash') != digest or run['plan'] is not None):
                continue
            if not answer.get('accepted'):
                self._failed(f'refused by the planner: {str(answer.get("reason"))[:200]}', now,
                             actions)
                return
            plan = answer.get('plan')
            run['plan'] = plan if isinstance(plan, int) and not isinstance(plan, bool) else -1
            running['plan'] = run['plan'] if run['plan'] > 0 else None
            self.changed = True
        if run['plan'] is None:
            if inputs.steady - run['sent'] > ANSWER_TIMEOUT:
                self._failed(f'no answer from the planner in {ANSWER_TIMEOUT:g} s', now,
                             actions)
            return
        for state in inputs.cast_states or ([inputs.cast_state] if inputs.cast_state else []):
            if state['time'] < run['sent']:
                continue  # from before our plan was sent
            if run['plan'] < 0 and state['source'] == 'cast_plan':
                run['plan'] = running['plan'] = state['plan']  # taken during a hold: started
            if state['plan'] == run['plan']:
                run['resumed'] = state['source'].removesuffix(RESUMED) + RESUMED
                if state['state'] == DONE:
                    self._decide(running['slot'], DONE_RESULT, '', running['attempt'], now,
                                 actions)
                    return
            elif run['plan'] > 0 and state['source'] == run['resumed']:
                run['plan'] = running['plan'] = state['plan']  # the same cast, after a hold
                self.changed = True
            elif run['plan'] > 0:
                self._failed(f'replaced by plan {state["plan"]} ({state["source"][:80]}) '
                             'before it was done', now, actions)
                return
        limit = self.mission.time_limits[running['cast']]
        if inputs.steady - run['limit_from'] > limit:
            latched = inputs.safety.get('state') if inputs.safety and inputs.safety.get(
                'latched') else None
            self._failed(f'time limit {limit:g} s passed'
                         + (f' (stopped by a safety latch: {latched})' if latched else ''),
                         now, actions)

    def _failed(self, reason, now, actions):
        running = self.state['running']
        self.state['running'] = None
        self._run = None
        self.changed = True
        policy = self.mission.on_failure
        actions.append({'log': 'warning', 'text': f'slot {running["slot"]}: cast failed: '
                        f'{reason}'})
        if policy == 'retry_once' and running['attempt'] == 1 and not (
                self.state['stop_after_cast']):
            self.state['retry'] = {'slot': running['slot'], 'reason': reason,
                                   'since': now}
            self.state['state'] = WAITING_STATE
            return
        self._decide(running['slot'], FAILED, reason, running['attempt'], now, actions)
        if policy == 'surface_and_stop':
            actions.append({'send': 'depth_command', 'value': 0.0})
            self._end(STOPPED, f'surface_and_stop: slot {running["slot"]} failed ({reason})')
            actions.append({'log': 'warning', 'text': 'surface_and_stop: depth_command 0 m '
                            'sent, mission stopped'})

    # Results.
    def _decide(self, slot, result, reason, attempts, now, actions, last=None):
        self._record(slot, result, reason, attempts, now, last)
        level = 'info' if result == DONE_RESULT else 'warning'
        actions.append({'log': level, 'text': f'slot {slot}: {result}'
                        + (f' ({reason})' if reason else '')})
        if self.state['stop_after_cast'] and not self.finished:
            self._end(STOPPED, 'stopped after the current cast (mission_stop)')

    def _record(self, slot, result, reason, attempts, now, last=None, running=None):
        running = running or self.state['running']
        if self.state['running'] is not None and self.state['running']['slot'] == slot:
            self.state['running'] = None
            self._run = None
        self._not_ready = None
        self.state['counts'][result] += 1
        entry = {'slot': slot, 'result': result, 'reason': reason, 'attempts': attempts,
                 'time': utc_text(now)}
        inputs = self._inputs
        if inputs is not None:
            entry.update(boot=inputs.boot, steady=round(inputs.steady, 3))
            if running and running['slot'] == slot and running.get('steady') is not None \
                    and running.get('boot') == inputs.boot:
                entry['duration'] = round(inputs.steady - running['steady'], 3)
        self.state['recent'] = (self.state['recent'] + [entry])[-RECENT:]
        end = (slot if last is None else last) + 1
        if result == MISSED:
            self.state['missed'] = add_range(self.state['missed'], slot, end - 1)[-MAX_RANGES:]
        else:
            ranges = add_range(self.state['ran'], slot, slot)
            while len(ranges) > MAX_RANGES:  # merge the oldest two: never run, conservatively
                ranges[:2] = [[ranges[0][0], ranges[1][1]]]
            self.state['ran'] = ranges
            if result != SKIPPED and running and running['slot'] == slot and \
                    running.get('steady') is not None:
                run = {'slot': slot, 'boot': running.get('boot', ''),
                       'steady': running['steady']}
                self.state['runs'] = (self.state['runs'] + [run])[-MAX_RUNS:]
        if self.state['next'] >= slot:  # a slot after a clock went back leaves next where it is
            self.state['next'] = max(self.state['next'], end)
        if not self.finished:
            self.state['state'] = STOPPING if self.state['stop_after_cast'] else WAITING_STATE
        self.changed = True

    def _rewind(self, now, actions, when):
        """Move the schedule back to the slot due at ``now``: the clock went back ``when``."""
        state, mission = self.state, self.mission
        seen = state['seen']
        due = mission.first_slot_after(now - mission.start_window)
        event = {'event': 'clock_back', 'from': utc_text(seen), 'to': utc_text(now)}
        state['clock'] = (state['clock'] + [event])[-CLOCK_EVENTS:]
        state['seen'] = now
        self.changed = True
        text = (f'the clock went back {seen - now:.0f} s {when} ({utc_text(seen)} -> '
                f'{utc_text(now)})')
        if due >= state['next']:
            actions.append({'log': 'warning', 'text': f'{text}: the schedule stays at slot '
                            f'{state["next"]}'})
            return
        state['missed'], again = cut_ranges(state['missed'], due)
        state['counts'][MISSED] -= again
        before = state['next']
        state['next'] = due
        state['first'] = min(state['first'], due)
        if state['state'] == FINISHED and state['reason'] == ALL_HAD_TURN:
            state['state'], state['reason'] = WAITING_STATE, ''
        actions.append({'log': 'warning', 'text': (
            f'{text}: the schedule moves back from slot {before} to slot {due}; {again} '
            'slot(s) recorded missed by the wrong clock are due again, slots that ran are not '
            'run again')})

    def _place(self, now, inputs, actions):
        """
        Give each cast of this boot the slot it really ran at, by the clock now and steady time.

        A cast run under a clock that was wrong ran at ``now - (steady now - its steady)``: that
        slot ran, the one the wrong clock named did not (and is due if still to come).
        """
        state, moved = self.state, 0
        for run in state['runs']:
            if run['boot'] != inputs.boot or run['steady'] > inputs.steady:
                continue
            slot = self.mission.nearest_slot(now - (inputs.steady - run['steady']))
            if slot != run['slot']:
                state['ran'] = add_range(remove_slot(state['ran'], run['slot']), slot, slot)
                run['slot'] = slot
                moved += 1
        missed = state['missed']
        for low, high in state['ran']:
            kept = []
            for a, b in missed:
                kept.extend(x for x in ([a, min(b, low - 1)], [max(a, high + 1), b])
                            if x[0] <= x[1])
            missed = kept
        before = sum(b - a + 1 for a, b in state['missed'])
        state['counts'][MISSED] -= before - sum(b - a + 1 for a, b in missed)
        state['missed'] = missed
        if moved:
            self.changed = True
            actions.append({'log': 'warning', 'text': (
                f'{moved} cast(s) of this boot ran at other slots than the wrong clock said: '
                'each is now kept at the slot it really ran at (by steady time)')})

    def note_clock(self, event):
        """Keep a clock event (``TrustedTime.update``'s) in the progress."""
        kept = {'event': event['event'], 'text': event['text'][:200]}
        self.state['clock'] = (self.state['clock'] + [kept])[-CLOCK_EVENTS:]
        self.changed = True

    def _end(self, state, reason):
        self.state['state'] = state
        self.state['reason'] = reason
        self.state['running'] = None
        self.state['retry'] = None
        self._run = None
        self.changed = True

    def describe(self, now):
        """Return the ``mission_state`` fields (JSON-able) at UTC ``now``."""
        state = self.state
        slot = None if self.finished else state['next'] + (1 if state['running'] else 0)
        due = self.mission.slot_time(slot) if slot is not None else None
        running = state['running']
        return {'name': self.mission.name, 'mission': self.mission.digest,
                'state': state['state'], 'reason': state['reason'],
                'next_slot': slot if due is not None else None,
                'next_time': utc_text(due) if due is not None else None,
                'slots': self.mission.slots,
                'current': dict(running) if running else None,
                'retry': state['retry']['slot'] if state['retry'] else None,
                'last': state['recent'][-1] if state['recent'] else None,
                'counts': dict(state['counts']), 'retried': state['retried'],
                'holds': state['holds'], 'utc': utc_text(now),
                'clock': state['clock'][-1] if state['clock'] else None}


def mission_state(runner, utc, steady, clock=None):
    """
    Return the ``mission_state`` message (a dict; JSON on the topic).

    Parameters
    ----------
    runner : MissionRunner or None
        The mission that runs; None: no mission (state ``idle``).
    utc : float
        UTC now, s since 1970.
    steady : float
        Steady time now, s (``time.monotonic()``), as the other messages carry it.
    clock : TrustedTime, optional
        The mission's clock: its source, whether it is trusted and what the schedule is
        planned from (``clock_source``, ``clock_trusted``, ``clock_basis``).

    """
    state = ({'name': '', 'state': IDLE, 'utc': None} if runner is None
             else runner.describe(utc))
    if clock is not None:
        state.update(clock_source=clock.source, clock_trusted=bool(clock.trusted),
                     clock_basis=clock.basis)
    state['time'] = float(steady)
    return state


def _digest(text):
    # The planner's plan_digest: how its answer names the plan it answers.
    return hashlib.sha256(text.encode('utf-8', 'surrogatepass')).hexdigest()[:12]


def _ranges(ranges):
    """Return kept slot ranges checked: a list of ``[low, high]`` whole numbers, sorted."""
    checked = []
    for low, high in list(ranges)[:2 * MAX_RANGES]:
        low, high = int(low), int(high)
        if not 0 <= low <= high:
            raise ValueError(f'slot range {low} .. {high}')
        checked = add_range(checked, low, high)
    return checked


def _checked_progress(progress, mission):
    """Return kept progress as a runner's state; raise MissionError if it is not sound."""
    problem = 'the kept progress is not sound'
    if not isinstance(progress, dict) or progress.get('mission') != mission.digest:
        raise MissionError((), 'the kept progress is of another mission')
    try:
        state = {'mission': mission.digest, 'name': mission.name,
                 'state': progress['state'], 'next': int(progress['next']),
                 'first': int(progress['first']), 'running': progress['running'],
                 'retry': progress['retry'],
                 'counts': {r: int(progress['counts'].get(r, 0)) for r in RESULTS},
                 'retried': int(progress['retried']), 'holds': int(progress['holds']),
                 'recent': list(progress['recent'])[-RECENT:],
                 'reason': str(progress['reason']),
                 'stop_after_cast': bool(progress['stop_after_cast']),
                 # Kept since the clock could lie; an older file: every slot before next ran.
                 'ran': _ranges(progress.get('ran', [[0, int(progress['next']) - 1]]
                                             if int(progress['next']) > 0 else [])),
                 'missed': _ranges(progress.get('missed', [])),
                 'runs': [{'slot': int(r['slot']), 'boot': str(r['boot']),
                           'steady': float(r['steady'])}
                          for r in progress.get('runs', [])][-MAX_RUNS:],
                 'seen': float(progress.get('seen', -math.inf)),
                 'clock': [dict(e) for e in progress.get('clock', [])][-CLOCK_EVENTS:]}
        if not math.isfinite(state['seen']):
            state['seen'] = -1e300
        running = state['running']
        if running is not None:
            running = {'slot': int(running['slot']), 'attempt': int(running['attempt']),
                       'cast': int(running['cast']), 'started': str(running['started']),
                       'plan': running.get('plan'), 'steady': running.get('steady'),
                       'boot': str(running.get('boot', ''))}
            if not isinstance(running['steady'], (int, float)) or isinstance(
                    running['steady'], bool):
                running['steady'] = None
            state['running'] = running
        if state['retry'] is not None:
            retry = state['retry']
            state['retry'] = {'slot': int(retry['slot']), 'reason': str(retry['reason']),
                              'since': float(retry['since'])}
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise MissionError((), f'{problem}: {error!r:.80}') from None
    if state['state'] not in MISSION_STATES or state['next'] < 0:
        raise MissionError((), f'{problem}: state {quote(state["state"])}')
    return state


__all__ = ['ANSWER_TIMEOUT', 'Inputs', 'Mission', 'MissionError', 'MissionRunner',
           'MissionSettings',
           'MISSION_STATES', 'ON_FAILURE', 'RESULTS', 'default_time_limit', 'key_path',
           'parse_mission', 'utc_seconds', 'utc_text', 'winch_not_ready']
