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
What the boards report, checked against what they were told (``docs/serial_protocol.md``).

:func:`parse_state` reads the stepper board's ``STATE``; :class:`RateCrossCheck` compares the
rate it reports with the rates it was sent. A board that applies another rate than commanded
(a lower clamp of its own, a firmware fault, its watchdog) moves the payload where the nodes
do not think it is, so a disagreement that lasts is a fault.
"""

import math

from .protocol import ProtocolError

STATE_FLAGS = ('OK', 'WDOG')
# s: the rates sent over this long may show in a report: the board's STATE comes every 0.1 s
# and after every command, the node reads its port every 0.05 s, and a board that ramps goes
# through the rates between two commands on the way.
REPORT_WINDOW = 0.3
# s: a disagreement that lasts this long is a fault, not a report caught mid-change.
MISMATCH_TIME = 0.5
# Hz and fraction: a board's timer cannot make every rate exactly, and STATE rounds it.
RATE_TOLERANCE = 2.0
RATE_TOLERANCE_FRACTION = 0.02


def parse_state(message):
    """
    Return ``(rate_hz, steps, flag)`` of a ``STATE`` message.

    Raises
    ------
    ProtocolError
        Not three fields, a rate that is not a finite number, steps not an integer, an unknown
        flag.

    """
    if len(message.fields) != 3:
        raise ProtocolError(f'STATE needs 3 fields, got {len(message.fields)}')
    rate_text, steps_text, flag = message.fields
    try:
        rate = float(rate_text)
        steps = int(steps_text)
    except ValueError:
        raise ProtocolError(f'STATE fields {",".join(message.fields)[:40]} do not parse') from None
    if not math.isfinite(rate):
        raise ProtocolError(f'STATE rate {rate_text} is not a finite number')
    if flag not in STATE_FLAGS:
        raise ProtocolError(f'STATE flag {flag[:12]!r} is not one of {", ".join(STATE_FLAGS)}')
    return rate, steps, flag


def _within(rate, low, high):
    return (low - RATE_TOLERANCE - RATE_TOLERANCE_FRACTION * abs(low) <= rate
            <= high + RATE_TOLERANCE + RATE_TOLERANCE_FRACTION * abs(high))


class RateCrossCheck:
    """
    Compares the rates a stepper board reports with the rates it was commanded.

    Times are seconds on any one clock, rates Hz (signed).

    Parameters
    ----------
    window : float
        Rates commanded this long before a report may show in it, s.
    mismatch_time : float
        How long reports must disagree in a row before it is a fault, s.

    """

    def __init__(self, window=REPORT_WINDOW, mismatch_time=MISMATCH_TIME):
        self.window = float(window)
        self.mismatch_time = float(mismatch_time)
        self._sent = []      # (time, rate): the last command before the window, and those in it
        self._since = None   # when the reports began to disagree

    def commanded(self, now, rate):
        """Record that the board was told ``rate`` at ``now``."""
        self._sent.append((float(now), float(rate)))
        self._forget(now)

    def _forget(self, now):
        while len(self._sent) > 1 and self._sent[1][0] <= now - self.window:
            self._sent.pop(0)

    def commanded_range(self, now):
        """Return ``(low, high)``: the rates sent that a report at ``now`` may show, or None."""
        self._forget(now)
        if not self._sent:
            return None
        rates = [rate for _, rate in self._sent]
        return min(rates), max(rates)

    def reported(self, now, rate):
        """
        Take the rate the board reports at ``now``; return a fault's text, or None.

        A report agrees when it lies in :meth:`commanded_range`, give or take
        ``RATE_TOLERANCE`` + ``RATE_TOLERANCE_FRACTION``. The fault is returned once the
        reports have disagreed for ``mismatch_time``; the count then starts again.
        """
        sent = self.commanded_range(now)
        if sent is None or _within(rate, *sent):
            self._since = None
            return None
        if self._since is None:
            self._since = float(now)
        if now - self._since < self.mismatch_time:
            return None
        self._since = None
        return (f'the board reports {rate:g} Hz but was commanded {sent[0]:g} .. {sent[1]:g} '
                f'Hz, for {self.mismatch_time:g} s in a row')

    def reset(self):
        """Forget every command and report (a new connection: the board starts stopped)."""
        self._sent.clear()
        self._since = None
