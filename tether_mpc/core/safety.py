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
The winch's safety layer: the last word on every pulse rate before it reaches the motor.

:class:`SafetyGuard` holds whatever the controller asks against what is known of the payload,
in this order: an operator stop (latched until released), a stall or slack (pulses sent
while the depth does not follow; latched), a move that overran its plan (latched), an input
that more than one publisher sends (until only one does), the cable paid out at its limit
(counted from the pulses, so no wrong depth can move it; no paying out), a cable out not known
after a restart (no paying out until the payload is seen at the surface), a depth reading that
is missing or stale (until it returns), and the depth envelope (no reeling in above
``surface_margin``, no paying out below ``max_depth``). Latched stops are released by the
operator; the others end by themselves when the cause is gone.
"""

from dataclasses import dataclass
import math

import numpy as np

from .json_text import json_object
from .settings import setting
from .settings import Settings
from .supervision import PublisherSettings

OPERATOR = 'operator stop'
STALL = 'stall or slack'
OVERRUN = 'move overran'
NO_DEPTH = 'no depth'
SURFACE = 'at the surface margin'
BOTTOM = 'at the maximum depth'
CABLE = 'at the cable-out limit'
# No cable left to reel in by the count, and the depth says the surface: reeling in on would
# pull the payload into the block, and run the count below zero (wrong at the next cast, and
# in the state a restart reads). Both must agree: a start without a kept count (0) with the
# payload at depth still reels it in.
CABLE_IN = 'at the surface by the cable count'
SURFACE_TOLERANCE = 0.05  # m: within this of the surface (or of a deeper surface_margin)
CABLE_UNKNOWN = 'cable out unknown'  # after a restart: no paying out until seen at the surface
BOARD = 'stepper board disagrees'  # it reports a rate other than the one commanded
# Depths no pressure reading can give: above the surface by more than a vacuum's worth of
# water (12 m at the settings' extremes), or deeper than the deepest ocean.
PLAUSIBLE_DEPTH = (-20.0, 12000.0)
# A setpoint may lie this far outside the envelope: a plan starts from where the payload is,
# which noise (or a payload already past an edge) can put outside.
PREVIEW_MARGIN = 0.5   # m
_PERIOD = PublisherSettings.specs()['publish_period'][1]
# The planner's own extremes: its longest preview at its shortest period.
PREVIEW_SPACING = (_PERIOD.low, _PERIOD.high)
MAX_PREVIEW_LENGTH = math.ceil(PublisherSettings.specs()['preview_time'][1].high
                               / _PERIOD.low) + 1


@dataclass(frozen=True)
class SafetySettings(Settings):
    """Limits the safety layer holds the motor to."""

    depth_timeout: float = setting(
        0.5, 's', 'No depth for this long stops the motor until depth returns', low=0.01,
        high=60.0, runtime=True)
    stall_time: float = setting(
        2.0, 's', 'Window over which depth must follow the pulses sent', low=0.1, high=60.0,
        runtime=True)
    stall_travel: float = setting(
        0.1, 'm', 'Expected travel in the window above which a stall can be judged', low=0.001,
        high=100.0, runtime=True)
    stall_fraction: float = setting(
        0.3, '', 'Depth moving less than this share of the expected travel is a stall or slack',
        low=0.0, high=1.0, runtime=True)
    overrun_tolerance: float = setting(
        0.2, 'm', 'Distance from the target that counts as not yet arrived', low=0.001,
        high=100.0, runtime=True)
    overrun_time: float = setting(
        10.0, 's', 'Not arrived this long after the planned end of a move stops the motor',
        low=0.1, high=3600.0, runtime=True)
    max_cable_out: float = setting(
        0.0, 'm', 'Most cable the winch may pay out, counted from the pulses on top of '
        'initial_cable_out (depth never exceeds cable out, so no wrong depth moves this line); '
        '0 uses max_depth', low=0.0, high=11000.0)


def check_depth(depth):
    """Return ``depth`` (m) as a float; raise ValueError if no depth sensor could read it."""
    if isinstance(depth, bool) or not isinstance(depth, (int, float)):
        raise ValueError(f'depth must be a number, got {type(depth).__name__}')
    low, high = PLAUSIBLE_DEPTH
    if not low <= depth <= high:  # also refuses NaN
        raise ValueError(f'depth {depth!r:.40} m is not a plausible reading ({low:g} .. '
                         f'{high:g} m)')
    return float(depth)


# Longest winch/safety text read (a real one is about 100 characters).
MAX_SAFETY_TEXT = 1024


def safety_state(hold, latched, holds, stopped, released=None):
    """
    Build the ``winch/safety`` message (a dict; JSON on the topic).

    Parameters
    ----------
    hold : str or None
        What holds the motor first; None: nothing (``state`` is then ``'ok'``).
    latched : bool
        Whether that hold is latched (only the operator releases it).
    holds : sequence of str
        Every reason that holds the motor, the first first.
    stopped : bool
        Whether the motor is held whatever is commanded (not only one way).
    released : sequence of str, optional
        The latches a release just cleared.

    """
    state = {'state': hold or 'ok', 'latched': bool(latched), 'holds': list(holds),
             'stopped': bool(stopped)}
    if released is not None:
        state['released'] = list(released)
    return state


def parse_safety(text):
    """
    Check a received ``winch/safety`` text; return ``state``, ``latched``, ``stopped``, ``holds``.

    ``state`` (text, at most 200 characters kept) and ``latched`` (true or false) are required;
    ``stopped`` defaults to ``latched`` and ``holds`` to none.

    Raises
    ------
    ValueError
        With a short reason, if the text is not a well-formed safety state.

    """
    safety = json_object(text, 'winch/safety', MAX_SAFETY_TEXT)
    state, latched = safety.get('state'), safety.get('latched')
    stopped, holds = safety.get('stopped', latched), safety.get('holds', [])
    if not isinstance(state, str) or not isinstance(latched, bool):
        raise ValueError('latched must be true or false, state text')
    if not isinstance(stopped, bool):
        raise ValueError('stopped must be true or false')
    if not isinstance(holds, list) or not all(isinstance(h, str) for h in holds):
        raise ValueError('holds must be a list of text')
    return {'state': state[:200], 'latched': latched, 'stopped': stopped,
            'holds': [h[:200] for h in holds]}


def check_preview(values, spacing, envelope):
    """
    Return a setpoint preview's values (m) as an array; raise ValueError if it is not one.

    Parameters
    ----------
    values : sequence of float
        The setpoints, m.
    spacing : float
        Time between them, s.
    envelope : DepthEnvelope
        The depths a setpoint may ask for (plus :data:`PREVIEW_MARGIN`).

    """
    low, high = PREVIEW_SPACING
    if not low <= spacing <= high:
        raise ValueError(f'preview spacing {spacing!r:.40} s is outside {low:g} .. {high:g} s')
    if not 2 <= len(values) <= MAX_PREVIEW_LENGTH:
        raise ValueError(f'preview of {len(values)} setpoints: 2 .. {MAX_PREVIEW_LENGTH} '
                         'expected')
    depths = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(depths)):
        raise ValueError('preview setpoints must be finite')
    low = min(envelope.surface_margin, 0.0) - PREVIEW_MARGIN
    high = envelope.max_depth + PREVIEW_MARGIN
    if depths.min() < low or depths.max() > high:
        raise ValueError(f'preview setpoints {depths.min():.6g} .. {depths.max():.6g} m are '
                         f'outside {low:g} .. {high:g} m')
    return depths


def contested_reason(publishers):
    """
    Return the hold reason for inputs more than one node publishes, or None.

    Parameters
    ----------
    publishers : dict
        ``{topic: [publishing node names]}`` of the inputs the winch obeys.

    """
    shared = [f'{topic} ({", ".join(sorted(names))})'
              for topic, names in sorted(publishers.items()) if len(names) > 1]
    return 'more than one publisher of ' + '; '.join(shared) if shared else None


class SafetyGuard:
    """
    Limits commanded pulse rates to what is safe, and counts the cable paid out.

    Parameters
    ----------
    settings : SafetySettings
    envelope : DepthEnvelope
        ``surface_margin`` and ``max_depth``.
    depth_per_pulse : float
        Nominal payload travel per pulse, m (for the stall check).
    cable_per_pulse : float, optional
        Cable paid out per pulse, m (the drum geometry); ``depth_per_pulse`` if not given.
    initial_cable_out : float, optional
        Cable out at the start, m, counted from the surface like the depth.

    """

    def __init__(self, settings, envelope, depth_per_pulse, cable_per_pulse=None,
                 initial_cable_out=0.0):
        self.settings = settings
        self.envelope = envelope
        self.depth_per_pulse = float(depth_per_pulse)
        self.cable_per_pulse = float(depth_per_pulse if cable_per_pulse is None
                                     else cable_per_pulse)
        self.initial_cable_out = float(initial_cable_out)
        self.latches = []           # latched stops, in the order they came
        self.holding = ()           # every reason the last limited command was held for
        self.contested = None       # reason: an input with more than one publisher
        self._depth = None          # (time, depth) of the last reading
        self._window = []           # (time, depth, pulses sent so far)
        self._pulses = 0.0
        self._target = None         # (target depth, planned arrival time)
        self.cable_known = True     # False after a restart that could not trust the count

    @property
    def latched(self):
        """Return the first latched stop still in place, or None."""
        return self.latches[0] if self.latches else None

    @property
    def cable_out(self):
        """Return the cable paid out, m, counted from the pulses applied."""
        return self.initial_cable_out + self._pulses * self.cable_per_pulse

    @property
    def max_cable_out(self):
        """Return the cable-out limit, m (``max_cable_out``, or ``max_depth`` for 0)."""
        return self.settings.max_cable_out or self.envelope.max_depth

    @property
    def stopped(self):
        """Return whether the motor is held whatever is commanded (not only one way)."""
        return bool(self.latches or self.contested or NO_DEPTH in self.holding)

    def retune(self, settings):
        """Take new :class:`SafetySettings` while running."""
        self.settings = settings

    def set_cable_out(self, cable_out, known=True):
        """
        Count the cable out from ``cable_out`` (m) now; ``known`` False holds paying out.

        The pulses already counted are kept (the stall window compares them), so only the
        starting point moves.
        """
        self.initial_cable_out = float(cable_out) - self._pulses * self.cable_per_pulse
        self.cable_known = bool(known)

    def operator_stop(self, stop):
        """
        Latch (True) or release (False) the operator stop; return the latches released.

        A release clears every latch. The stall window starts again, and the overrun check
        waits for a fresh plan (the old plan's arrival time has passed while stopped).
        """
        if stop:
            self.latch(OPERATOR)
            return []
        released, self.latches = self.latches, []
        self._window.clear()
        self._target = None
        return released

    def latch(self, reason):
        """Stop the motor for ``reason`` (text) until the operator releases it."""
        if reason not in self.latches:
            self.latches.append(reason)

    def contest(self, reason):
        """Hold the motor for ``reason`` (an input with more than one publisher); None: end."""
        self.contested = reason

    def depth(self, now, depth):
        """Take a depth reading (m) at ``now`` (s)."""
        self._depth = (now, float(depth))
        self._window.append((now, float(depth), self._pulses))
        while self._window and now - self._window[0][0] > self.settings.stall_time:
            self._window.pop(0)

    def plan(self, target_depth, arrival_time):
        """Take the current move's target (m) and planned arrival (s); None: no move."""
        self._target = None if target_depth is None else (float(target_depth),
                                                          float(arrival_time))

    def applied(self, rate, dt):
        """Account ``rate`` (Hz, signed) applied for ``dt`` s (cable out, stall check)."""
        if math.isfinite(rate) and math.isfinite(dt):
            self._pulses += rate * dt

    def limit(self, now, rate):
        """
        Return ``(allowed_rate, reason)`` for a commanded ``rate`` (Hz, positive down).

        ``reason`` is None when the command passes unchanged; every reason that holds it is
        in :attr:`holding`, the first one first.
        """
        for latch in (self._stalled(), self._overran(now)):
            if latch is not None:
                self.latch(latch)
        self.holding = tuple(self.latches) + self._holds(now, rate)
        return (0.0, self.holding[0]) if self.holding else (rate, None)

    def _holds(self, now, rate):
        holds = [] if self.contested is None else [self.contested]
        if rate > 0.0 and not self.cable_known:
            holds.append(CABLE_UNKNOWN)
        if rate > 0.0 and self.cable_out >= self.max_cable_out:
            holds.append(CABLE)
        if self._depth is None or now - self._depth[0] > self.settings.depth_timeout:
            return tuple(holds + [NO_DEPTH])
        depth = self._depth[1]
        if rate < 0.0 and depth <= self.envelope.surface_margin:
            holds.append(SURFACE)
        elif rate < 0.0 and self.cable_out <= 0.0 and depth <= max(
                self.envelope.surface_margin, 0.0) + SURFACE_TOLERANCE:
            holds.append(CABLE_IN)
        if rate > 0.0 and depth >= self.envelope.max_depth:
            holds.append(BOTTOM)
        return tuple(holds)

    def _stalled(self):
        s = self.settings
        if len(self._window) < 2 or self._window[-1][0] - self._window[0][0] < 0.9 * s.stall_time:
            return None
        # Net travel, signed: a reversal inside the window is not mistaken for a stall.
        pulses = [entry[2] for entry in self._window]
        expected = (pulses[-1] - pulses[0]) * self.depth_per_pulse
        # Nor judged at all while the window holds one: the net travel of a window around a turn
        # is small and a depth reading late by a tenth of a second (a loaded computer, a slow
        # sensor) cancels it; a payload held fast is caught a window after the turn.
        if (max(pulses) - min(pulses)) * self.depth_per_pulse - abs(expected) > s.stall_travel:
            return None
        moved = self._window[-1][1] - self._window[0][1]
        if abs(expected) >= s.stall_travel and moved * (1.0 if expected > 0 else -1.0) < (
                s.stall_fraction * abs(expected)):
            return STALL
        return None

    def _overran(self, now):
        if self._target is None or self._depth is None:
            return None
        target, arrival = self._target
        late = now - arrival > self.settings.overrun_time
        if late and abs(self._depth[1] - target) > self.settings.overrun_tolerance:
            return OVERRUN
        return None
