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
A repeated condition logged when it starts and when it ends, with a count: the log stays bounded.

A buoy idle at the surface for weeks has its controller ask to reel in about ten times a
second, and the stepper holds the motor each time: a line per occurrence, or even one per 2 s,
is hundreds of MB a month. :class:`Episodes` turns a condition seen again and again into one
line when it starts, one line when it has not been seen for ``quiet`` s (how many times, over
how long), and, while it lasts, one line per ``summary`` s. Pure: the caller passes steady time
and logs the lines returned.
"""


class Episodes:
    """
    Repeated conditions, each said when it starts, every ``summary`` s, and when it ends.

    Parameters
    ----------
    quiet : float
        A condition not seen for this long has ended, s.
    summary : float
        While one lasts, a line every this many s (0: none).

    """

    def __init__(self, quiet=10.0, summary=3600.0):
        if not quiet > 0 or not summary >= 0:
            raise ValueError(f'quiet must be > 0 s and summary >= 0 s, got {quiet!r}, '
                             f'{summary!r}')
        self.quiet = float(quiet)
        self.summary = float(summary)
        self._open = {}  # kind: {'text', 'first', 'last', 'count', 'said', 'since_said'}

    def seen(self, kind, text, now):
        """
        Note one occurrence of ``kind`` (described by ``text``) at steady ``now``.

        Returns
        -------
        list of str
            The lines to log now: its start, or a summary that is due (usually none).

        """
        lines = self.tick(now)
        episode = self._open.get(kind)
        if episode is None:
            self._open[kind] = {'text': text, 'first': now, 'last': now, 'count': 1,
                                'said': now, 'since_said': 0}
            lines.append(f'{text} (repeats are counted, not logged, until it has not happened '
                         f'for {self.quiet:g} s)')
            return lines
        episode['last'] = now
        episode['count'] += 1
        episode['since_said'] += 1
        if self.summary and now - episode['said'] >= self.summary:
            lines.append(f'{text}: still, {episode["since_said"]} more time(s) in the last '
                         f'{now - episode["said"]:.0f} s ({episode["count"]} since '
                         f'{now - episode["first"]:.0f} s ago)')
            episode['said'], episode['since_said'] = now, 0
        return lines

    def tick(self, now):
        """Return the end lines of the conditions not seen for ``quiet`` s at steady ``now``."""
        lines = []
        for kind, episode in list(self._open.items()):
            if now - episode['last'] >= self.quiet:
                del self._open[kind]
                lines.append(f'{episode["text"]}: ended, {episode["count"]} time(s) over '
                             f'{episode["last"] - episode["first"]:.0f} s (none for '
                             f'{self.quiet:g} s)')
        return lines

    def active(self, kind):
        """Return whether ``kind`` is under way."""
        return kind in self._open


__all__ = ['Episodes']
