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
The shore protocol: MQTT topics, message schemas and the checks buoy and shore share.

Everything a buoy sends or takes over MQTT is one JSON object under ``tether/<buoy>/<kind>``
(docs/ashore.md has the picture and every field):

- ``telemetry`` (buoy -> shore, retained): :func:`telemetry`, a compact summary.
- ``event`` (buoy -> shore): a hold begun or ended (:func:`hold_scores` scores it), a safety
  change.
- ``reply`` (buoy -> shore, retained): the answer to one command, :func:`reply`.
- ``status`` (buoy -> shore, retained; the Last Will says ``offline``).
- ``cmd`` (shore -> buoy): a command, checked by :func:`parse_command` (schema and size),
  :func:`check_fresh` (timestamp window), :class:`SequenceBook` (per-sender sequence) and
  :func:`check_envelope` (the planner's own rules, through :class:`Trajectory`).

Telemetry, events and replies carry the buoy's sequence number ``seq`` (one counter, from 1,
kept across restarts by the outbox), so a reader can tell a gap from a duplicate; every
message carries ``t``, UTC seconds. Pure: the standard library and the core only.
"""

import json
import math
import re

from .settings import DepthEnvelope
from .settings import quote
from .settings import shorten
from .settings import WinchLimits
from .trajectory import CastPlanError
from .trajectory import check_plan_size
from .trajectory import move_plan
from .trajectory import takes_no_time
from .trajectory import Trajectory
from .trajectory import TrajectorySettings

ROOT = 'tether'
TELEMETRY = 'telemetry'
EVENT = 'event'
REPLY = 'reply'
STATUS = 'status'
CMD = 'cmd'
KINDS = (TELEMETRY, EVENT, REPLY, STATUS, CMD)
# What a buoy stores and forwards (in order, by sequence number); status is connection state.
FORWARDED = (TELEMETRY, EVENT, REPLY)
# Names of buoys and senders: no MQTT wildcard or level separator, short enough to log.
NAME_PATTERN = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$')
# The commands, and the fields each carries besides sender, seq, time and command.
DEPTH = 'depth'
CAST = 'cast'
STOP = 'stop'
RELEASE = 'release'
TARE = 'tare'
COMMANDS = {DEPTH: (DEPTH,), CAST: ('plan',), STOP: (), RELEASE: (), TARE: ()}
COMMAND_KEYS = ('sender', 'seq', 'time', 'command')
# Sequence numbers stay exact in any JSON reader (doubles): at most 2**53.
MAX_SEQ = 2 ** 53
# The ROS topic each command is published on.
COMMAND_TOPIC = {DEPTH: 'depth_command', CAST: 'cast_plan', STOP: 'winch/stop',
                 RELEASE: 'winch/stop', TARE: 'tare'}
# Decimal places kept in telemetry: mm of depth, ms of time (compact on a paid link).
DEPTH_DECIMALS = 3
TIME_DECIMALS = 3
# Longest reason text a reply carries.
MAX_REASON = 300


class CommandRefused(ValueError):
    """
    A command that is not taken; ``str()`` is the reason.

    ``sender`` and ``seq`` are those of the command when they could be read (None otherwise),
    so that the reply names the command it answers.
    """

    def __init__(self, reason, sender=None, seq=None, command=None):
        super().__init__(shorten(reason, MAX_REASON))
        self.sender = sender
        self.seq = seq
        self.command = command


def check_name(name, what='buoy'):
    """Return ``name`` if it can be a buoy's or sender's name (a topic level); else ValueError."""
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ValueError(f'{what} name {quote(name)}: expected 1 to 64 letters, digits, _ . -, '
                         'starting with a letter or digit')
    return name


def topic(buoy, kind):
    """Return the MQTT topic of ``kind`` (one of :data:`KINDS`) for ``buoy``."""
    if kind not in KINDS:
        raise ValueError(f'unknown kind {quote(kind)} (known: {", ".join(KINDS)})')
    return f'{ROOT}/{check_name(buoy)}/{kind}'


def parse_topic(name):
    """Return ``(buoy, kind)`` of a topic of the protocol; raise ValueError for any other."""
    parts = name.split('/') if isinstance(name, str) else []
    if len(parts) != 3 or parts[0] != ROOT or parts[2] not in KINDS:
        raise ValueError(f'not a {ROOT}/<buoy>/<kind> topic: {quote(name)}')
    return check_name(parts[1]), parts[2]


def _number(name, value, error):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f'{name}: expected a number, got {quote(value)}')
    try:
        number = float(value)
    except OverflowError:
        raise error(f'{name}: {quote(value)} is too large a number') from None
    if not math.isfinite(number):
        raise error(f'{name}: must be finite, got {quote(value)}')
    return number


def _load_json(payload, max_bytes, what):
    if not isinstance(payload, (bytes, bytearray, str)):
        raise CommandRefused(f'{what}: expected bytes, got {type(payload).__name__}')
    size = len(payload.encode('utf-8', 'surrogatepass') if isinstance(payload, str) else payload)
    if size > max_bytes:
        raise CommandRefused(f'{what} is {size} bytes, more than the {max_bytes} accepted')
    try:
        text = payload.decode('utf-8') if isinstance(payload, (bytes, bytearray)) else payload
        return json.loads(text, parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as error:
        raise CommandRefused(f'{what} is not JSON: {shorten(error, 120)}') from None


def _no_constant(name):
    raise ValueError(f'{name} is not a JSON number')


def parse_command(payload, max_bytes):
    """
    Check a command's schema and size; return it as a dict.

    Parameters
    ----------
    payload : bytes or str
        The MQTT payload: a JSON object ``{"sender": str, "seq": int, "time": s (UTC),
        "command": one of COMMANDS, ...}`` with ``depth`` (m, positive down) for ``depth`` and
        ``plan`` (a cast plan object) for ``cast``; no other keys.
    max_bytes : int
        Largest payload taken, bytes.

    Returns
    -------
    dict
        ``sender``, ``seq`` (int), ``time`` (float), ``command`` and its own field.

    Raises
    ------
    CommandRefused
        With the reason (and the sender and seq when they could be read).

    """
    data = _load_json(payload, max_bytes, 'command')
    if not isinstance(data, dict):
        raise CommandRefused(f'command must be a JSON object, got {type(data).__name__}')
    sender = data.get('sender')
    seq = data.get('seq')
    known_sender = sender if isinstance(sender, str) and NAME_PATTERN.match(sender) else None
    known_seq = seq if isinstance(seq, int) and not isinstance(seq, bool) else None
    name = data.get('command')

    def refuse(reason):
        return CommandRefused(reason, known_sender, known_seq,
                              name if isinstance(name, str) and name in COMMANDS else None)

    try:
        check_name(sender, 'sender')
    except ValueError as error:
        raise refuse(str(error)) from None
    if known_seq is None or not 1 <= seq <= MAX_SEQ:
        raise refuse(f'seq: expected a whole number 1 .. 2**53, got {quote(seq)}')
    if name not in COMMANDS:
        raise refuse(f'command: {quote(name)} is not one of {", ".join(COMMANDS)}')
    allowed = COMMAND_KEYS + COMMANDS[name]
    unknown = sorted((key for key in data if key not in allowed), key=str)
    if unknown:
        raise refuse(f'{name}: unknown key(s) {", ".join(quote(k, 30) for k in unknown[:4])} '
                     f'(allowed: {", ".join(allowed)})')
    missing = [key for key in allowed if key not in data]
    if missing:
        raise refuse(f'{name}: missing {", ".join(missing)}')
    command = {'sender': sender, 'seq': seq, 'command': name}
    try:
        command['time'] = _number('time', data['time'], CommandRefused)
        if name == DEPTH:
            command[DEPTH] = _number(DEPTH, data[DEPTH], CommandRefused)
    except CommandRefused as error:
        raise refuse(str(error)) from None
    if name == CAST:
        if not isinstance(data['plan'], dict):
            raise refuse(f'plan: expected a cast plan object, got {quote(data["plan"])}')
        command['plan'] = data['plan']
    return command


def check_fresh(command, now, window):
    """
    Refuse (CommandRefused) a command whose ``time`` is not within ``window`` s of ``now``.

    ``now`` is UTC seconds; a command from the future beyond the window (a wrong clock ashore)
    is refused too.
    """
    age = now - command['time']
    if not -window <= age <= window:
        what = f'{age:.1f} s old' if age > 0 else f'{-age:.1f} s in the future'
        raise CommandRefused(f'stale: sent {what}, outside the {window:g} s window (check the '
                             'clocks ashore and on the buoy)', command['sender'], command['seq'],
                             command['command'])


def check_envelope(command, envelope=None, limits=None, trajectory_settings=None):
    """
    Refuse (CommandRefused) a depth or cast outside what the planner would run.

    The same rules as ``trajectory_publisher`` (which checks again): the target or plan is
    made into a :class:`Trajectory` within the depth envelope and motor limits; a plan is also
    refused above ``MAX_SEGMENTS`` segments or when it takes no time.

    Returns
    -------
    dict or None
        The cast plan to send (``cast``), else None.

    """
    envelope = envelope or DepthEnvelope()
    limits = limits or WinchLimits()
    trajectory_settings = trajectory_settings or TrajectorySettings()
    name = command['command']
    try:
        if name == DEPTH:
            # From the surface: the target itself is what is checked against the envelope.
            Trajectory(move_plan(0.0, command[DEPTH]), limits, trajectory_settings, 0.0,
                       envelope)
            return None
        if name == CAST:
            plan = check_plan_size(command['plan'])
            if takes_no_time(plan):
                raise CastPlanError('cast plan takes no time (no move, no hold): nothing to run')
            Trajectory(plan, limits, trajectory_settings, 0.0, envelope)
            return plan
    except (CastPlanError, ValueError, ArithmeticError, LookupError, TypeError,
            RecursionError) as error:
        raise CommandRefused(f'outside the envelope: {shorten(error, 240)}', command['sender'],
                             command['seq'], name) from None
    return None


class SequenceBook:
    """
    The newest sequence number taken from each sender: a replayed or reordered one is refused.

    Parameters
    ----------
    known : dict, optional
        ``{sender: seq}`` kept from before (the outbox stores it across restarts).

    """

    def __init__(self, known=None):
        self.last = dict(known or {})

    def check(self, command):
        """Refuse (CommandRefused) a command whose seq is not above its sender's last."""
        last = self.last.get(command['sender'], 0)
        if command['seq'] <= last:
            why = 'replayed' if command['seq'] == last else 'reordered or replayed'
            raise CommandRefused(f'{why}: seq {command["seq"]} from {command["sender"]} is not '
                                 f'above the last taken, {last}', command['sender'],
                                 command['seq'], command['command'])

    def take(self, command):
        """Note a command's seq as its sender's newest."""
        self.last[command['sender']] = command['seq']


def command_payload(sender, seq, time, command, **fields):
    """Return the JSON bytes of a command (the shore tool's side of :func:`parse_command`)."""
    return json.dumps({'sender': sender, 'seq': int(seq), 'time': float(time),
                       'command': command, **fields}, separators=(',', ':'),
                      allow_nan=False).encode('utf-8')


def _round(value, decimals):
    return None if value is None or not math.isfinite(value) else round(float(value), decimals)


def telemetry(seq, now, depth=None, setpoint=None, cast=None, safety=None, controller=None,
              dropped=0, mission=None):
    """
    Build the compact telemetry summary.

    Parameters
    ----------
    seq : int
        The buoy's sequence number.
    now : float
        UTC time, s.
    depth, setpoint : float, optional
        Measured depth and setpoint, m (positive down); None when not heard yet.
    cast : dict, optional
        The newest cast state (:func:`tether_mpc.core.cast_state.parse_cast_state`).
    safety : dict, optional
        The newest ``winch/safety`` object (``state``, ``latched``).
    controller : dict, optional
        The newest ``controller_status`` object (``state``, ``command_hz``).
    dropped : int
        Messages the outbox has dropped so far (full while the link was down).
    mission : dict, optional
        The newest ``mission_state`` object (``state``), when a mission node runs.

    Returns
    -------
    dict
        ``seq``, ``t`` (s), ``depth``, ``sp`` (m), ``cast`` (state), ``plan``, ``seg``
        (segment/segments), ``safety`` (state), ``latched``, ``ctrl`` (state), ``hz`` (the
        commanded pulse rate, Hz, positive paying out), ``dropped`` and ``mission`` (the
        mission's state, or None: no mission node heard).

    """
    cast = cast or {}
    safety = safety or {}
    controller = controller or {}
    rate = controller.get('command_hz')
    return {'seq': int(seq), 't': round(float(now), TIME_DECIMALS),
            'depth': _round(depth, DEPTH_DECIMALS), 'sp': _round(setpoint, DEPTH_DECIMALS),
            'cast': cast.get('state'), 'plan': cast.get('plan'),
            'seg': f'{cast["segment"]}/{cast["segments"]}' if 'segment' in cast else None,
            'safety': safety.get('state'), 'latched': safety.get('latched'),
            'ctrl': controller.get('state'),
            'hz': _round(rate, 1) if isinstance(rate, (int, float)) else None,
            'dropped': int(dropped),
            'mission': shorten(mission['state'], 20) if isinstance(
                (mission or {}).get('state'), str) else None}


def encode(message):
    """Return the compact JSON bytes of a message (no spaces, no NaN)."""
    return json.dumps(message, separators=(',', ':'), allow_nan=False).encode('utf-8')


def reply(seq, now, command, accepted, reason='', answer=None):
    """
    Build the reply to one command.

    Parameters
    ----------
    seq : int
        The buoy's sequence number.
    now : float
        UTC time, s.
    command : dict or CommandRefused
        The command answered (its ``sender``, ``seq``, ``command``; None when unreadable).
    accepted : bool
        Whether the node that takes it took it.
    reason : str
        Why not, or what the node said.
    answer : dict, optional
        The node's own answer on ``command_result``.

    """
    if isinstance(command, CommandRefused):
        sender, cmd_seq, name = command.sender, command.seq, command.command
    else:
        sender, cmd_seq, name = command['sender'], command['seq'], command['command']
    message = {'seq': int(seq), 't': round(float(now), TIME_DECIMALS), 'sender': sender,
               'cmd_seq': cmd_seq, 'command': name, 'accepted': bool(accepted),
               'reason': shorten(reason, MAX_REASON)}
    if answer is not None:
        message['answer'] = answer
    return message


def hold_scores(hold):
    """
    Score a hold the planner reported (a parsed ``hold_event``): its depths against its target.

    Returns
    -------
    dict
        ``mse`` (m^2), ``mean`` (m, positive means too deep) and ``max_abs`` (m) of the
        measured depth's error (None without readings), ``n`` (readings), ``s`` (the hold's
        length, s), ``ended`` (``time``, ``settled``, ``interrupted``) and ``settled`` (s from
        the hold's start until the depth settled; None if it did not, or was not asked to).

    """
    n, target = hold['samples'], hold['target_depth']
    scores = {'mse': None, 'mean': None, 'max_abs': None, 'n': n,
              's': round(max(hold['end'] - hold['start'], 0.0), 3), 'ended': hold['ended'],
              'settled': (None if hold['settled'] is None
                          else round(hold['settled'] - hold['start'], 3))}
    if n:
        mean = hold['mean_depth'] - target
        scores.update(mse=round(hold['std_depth'] ** 2 + mean ** 2, 9), mean=round(mean, 6),
                      max_abs=round(max(abs(hold['max_depth'] - target),
                                        abs(hold['min_depth'] - target)), 6))
    return scores


def hold_event(kind, seq, now, hold, scores=None):
    """
    Build a ``hold_begun`` or ``hold_ended`` event of ``hold``.

    ``hold`` is a parsed ``cast_state`` (for a hold begun) or ``hold_event`` (ended): both
    carry ``plan``, ``segment`` and ``target_depth``.
    """
    message = {'seq': int(seq), 't': round(float(now), TIME_DECIMALS), 'event': kind,
               'plan': hold['plan'], 'seg': hold['segment'],
               'target': _round(hold['target_depth'], DEPTH_DECIMALS)}
    if scores is not None:
        message['scores'] = scores
    return message


def safety_event(seq, now, safety):
    """Build a ``safety`` event from a ``winch/safety`` object."""
    holds = safety.get('holds') if isinstance(safety.get('holds'), list) else []
    return {'seq': int(seq), 't': round(float(now), TIME_DECIMALS), 'event': 'safety',
            'state': shorten(safety.get('state', ''), 120),
            'latched': bool(safety.get('latched')),
            'holds': [shorten(hold, 80) for hold in holds[:8]]}


def missing(seqs):
    """Return the gaps of a set of sequence numbers as ``[(first, last), ...]`` missing."""
    ordered = sorted(set(seqs))
    return [(a + 1, b - 1) for a, b in zip(ordered, ordered[1:]) if b - a > 1]
