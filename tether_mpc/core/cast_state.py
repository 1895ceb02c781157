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
The ``cast_state`` message: where the planner's plan is, as one JSON object.

The trajectory publisher builds it with :func:`cast_state` and sends :func:`cast_state_text`;
every reader takes it through :func:`parse_cast_state`, which refuses anything malformed with a
ValueError instead of letting a missing field crash the reader.

Fields (all states): ``state`` (one of :data:`STATES`), ``plan`` (plan number, 0 before the
first), ``segment`` (from 1; 0 while waiting), ``segments`` (how many), ``source`` (what started
the plan, text) and ``time`` (s, when the state was published).

- ``waiting``: no plan runs yet.
- ``moving``, ``holding``, ``done``: also ``target_depth`` (m, the current segment's depth),
  ``hold_start`` and ``hold_end`` (s, the current segment's hold) and ``plan_start`` and
  ``plan_end`` (s).
- ``moving``, ``holding``, ``done`` of a segment whose hold is "until settled": also
  ``settle_tolerance`` (m), ``settle_time`` (s) and ``settled`` (true once the hold has
  settled and was ended early; ``hold_end`` and ``plan_end`` are then the re-timed ones).
  Messages without them (older planners, other segments) are read as before.
- ``paused``: a latched safety hold stopped the plan; the setpoint stays at ``target_depth``
  (m, where the payload was) until the hold is released, then the rest of the plan is started
  again from there as a new plan. The interrupted plan's times no longer apply, so none are
  sent.

All times (``time``, ``plan_start``, ``hold_start``, ``hold_end``, ``plan_end``) are steady
time, ``time.monotonic()`` of the planner, which every process on the same machine shares; they
are not ROS or wall-clock time (a bag's receive stamps are, and need converting).
"""

import json
import math

from .json_text import json_object

from .trajectory import DONE
from .trajectory import HOLDING
from .trajectory import MOVING
from .trajectory import WAITING

PAUSED = 'paused'
# Appended to the source of what is left of a paused cast, re-planned on release.
RESUMED = ' (resumed)'
STATES = (WAITING, MOVING, HOLDING, DONE, PAUSED)
# A real message is about 300 characters; anything far longer is not ours.
MAX_TEXT_LENGTH = 4096
MAX_SOURCE_LENGTH = 200
PLAN_TIMES = ('plan_start', 'hold_start', 'hold_end', 'plan_end')
SETTLE_FIELDS = ('settle_tolerance', 'settle_time', 'settled')
_COUNTS = ('plan', 'segment', 'segments')
_NUMBERS_FOR = {
    WAITING: (),
    MOVING: ('target_depth',) + PLAN_TIMES,
    HOLDING: ('target_depth',) + PLAN_TIMES,
    DONE: ('target_depth',) + PLAN_TIMES,
    PAUSED: ('target_depth',),
}


def cast_state(now, trajectory=None, plan=0, source='', paused_depth=None):
    """
    Build the cast state of ``trajectory`` at ``now``.

    Parameters
    ----------
    now : float
        Steady time, s (``time.monotonic()``).
    trajectory : tether_mpc.core.trajectory.Trajectory, optional
        The plan that runs; None before the first plan (state ``waiting``).
    plan : int, optional
        The plan's number, from 1.
    source : str, optional
        What started the plan (e.g. ``depth_command 5 m``).
    paused_depth : float, optional
        Where the setpoint is held, m, while a safety hold pauses ``trajectory``.

    Returns
    -------
    dict
        The fields listed in the module's description.

    """
    if trajectory is None:
        return {'state': WAITING, 'segment': 0, 'segments': 0, 'plan': 0, 'source': '',
                'time': float(now)}
    count = len(trajectory.segments)
    if paused_depth is not None:
        _, segment = trajectory.phase(now)
        return {'state': PAUSED, 'segment': min(max(segment, 1), count), 'segments': count,
                'plan': int(plan), 'source': str(source)[:MAX_SOURCE_LENGTH],
                'target_depth': float(paused_depth), 'time': float(now)}
    phase, segment = trajectory.phase(now)
    current = trajectory.segments[max(segment, 1) - 1]
    state = {'state': phase, 'segment': segment, 'segments': count, 'plan': int(plan),
             'source': str(source)[:MAX_SOURCE_LENGTH], 'target_depth': float(current.depth),
             'hold_start': float(current.hold_start), 'hold_end': float(current.end_time),
             'plan_start': float(trajectory.start_time), 'plan_end': float(trajectory.end_time),
             'time': float(now)}
    if current.settle is not None:
        tolerance, seconds = current.settle
        state.update(settle_tolerance=float(tolerance), settle_time=float(seconds),
                     settled=bool(current.settled))
    return state


def cast_state_text(state):
    """Return the JSON text of a cast state built by :func:`cast_state`."""
    return json.dumps(state, allow_nan=False)


def _finite(state, name):
    value = state.get(name)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} must be a number, got {value!r:.40}')
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return float(value)


def parse_cast_state(text):
    """
    Check a received cast state and return it as a plain dict.

    Parameters
    ----------
    text : str
        The ``cast_state`` message's data.

    Returns
    -------
    dict
        ``state``, ``plan``, ``segment``, ``segments``, ``source``, ``time`` and the numbers
        that state carries (see the module's description); unknown fields are left out.

    Raises
    ------
    ValueError
        With a short reason, if the text is not a well-formed cast state.

    """
    state = json_object(text, 'cast state', MAX_TEXT_LENGTH)
    name = state.get('state')
    if name not in STATES:
        raise ValueError(f'unknown cast state {name!r:.40} (known: {", ".join(STATES)})')
    result = {'state': name}
    for field in _COUNTS:
        value = state.get(field)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f'{field} must be a whole number >= 0, got {value!r:.40}')
        result[field] = value
    source = state.get('source', '')
    if not isinstance(source, str) or len(source) > MAX_SOURCE_LENGTH:
        raise ValueError(f'source must be text of at most {MAX_SOURCE_LENGTH} characters')
    result['source'] = source
    result['time'] = _finite(state, 'time')
    for field in _NUMBERS_FOR[name]:
        result[field] = _finite(state, field)
    if name == WAITING:
        return result
    if result['plan'] < 1 or not 1 <= result['segment'] <= result['segments']:
        raise ValueError(f'{name} needs plan >= 1 and 1 <= segment <= segments, got plan '
                         f'{result["plan"]}, segment {result["segment"]}/{result["segments"]}')
    if name != PAUSED:
        times = [result[field] for field in PLAN_TIMES]
        if times != sorted(times):
            raise ValueError('plan_start <= hold_start <= hold_end <= plan_end does not hold')
        _check_settle(state, result)
    return result


def _check_settle(state, result):
    """Add the settle fields of ``state`` to ``result``: all three, or none."""
    given = [field in state for field in SETTLE_FIELDS]
    if not any(given):
        return
    if not all(given):
        raise ValueError(f'{", ".join(SETTLE_FIELDS)} come together or not at all')
    for field in ('settle_tolerance', 'settle_time'):
        value = _finite(state, field)
        if not value > 0.0:
            raise ValueError(f'{field} must be positive, got {value!r}')
        result[field] = value
    if not isinstance(state['settled'], bool):
        raise ValueError(f'settled must be true or false, got {state["settled"]!r:.40}')
    result['settled'] = state['settled']
