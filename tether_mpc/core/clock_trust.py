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
Wall-clock time that can be trusted before anything acts on it.

A buoy computer without a real-time clock boots with the last saved time, or 1970, and NTP (or
the cellular network, or GPS) steps it later, possibly the wrong way first. :class:`TrustedTime`
is fed the wall clock, steady time (s since boot, ``CLOCK_MONOTONIC``) and whether the clock is
synchronised, and says what UTC time to act on:

- ``clock_source`` ``trusted``: the wall clock is always believed (the simulator, tests, a
  computer with a real-time clock);
- ``clock_source`` ``system``: it is believed once the system says it is synchronised
  (systemd-timesyncd or chrony: ``timedatectl show -p NTPSynchronized``, the kernel's
  ``adjtimex`` state, ``/run/systemd/timesync/synchronized``). Before that, the time is planned
  from steady time since the last trusted time kept on disk (:meth:`TrustedTime.anchor`): the
  same boot, exactly; a later boot, as a lower bound (the kept time plus the time since this
  boot); with nothing kept, there is no time to act on (``now`` None).

Once trusted, the time goes on from steady time, so a later step of the wall clock is never a
silent re-plan: any change of the wall clock against steady time larger than
``max_clock_jump``, either way, is an event with both times (:meth:`TrustedTime.update`), and
under ``trusted`` the new wall time is taken (it is the source); under ``system`` it is taken
when the system still says synchronised.
"""

from dataclasses import dataclass
import datetime

from .settings import setting
from .settings import Settings

TRUSTED = 'trusted'
SYSTEM = 'system'
CLOCK_SOURCES = (TRUSTED, SYSTEM)
# How the time acted on was found.
WALL = 'wall clock'
SAME_BOOT = 'steady time since the last trusted time (this boot)'
LOWER_BOUND = 'the last trusted time kept plus the time since this boot (a lower bound)'
NONE = 'no trusted time yet'
KEPT_CHANGES = 16  # steps of the time acted on kept for utc_at (a hold spans at most a few)


@dataclass(frozen=True)
class ClockSettings(Settings):
    """Whether the wall clock is believed, and how large a step of it is an event."""

    clock_source: str = setting(
        TRUSTED, '', 'When the wall clock is trusted: trusted, always (simulator, tests, a '
        'real-time clock); system, once systemd-timesyncd or chrony says it is synchronised '
        '(before that the mission plans from steady time since the last trusted time kept)',
        choices=CLOCK_SOURCES)
    max_clock_jump: float = setting(
        60.0, 's', 'A change of the wall clock against steady time larger than this, either '
        'way, is a clock step: logged with both times, and the schedule follows it (slots '
        'already run are never run again)', low=1.0, high=86400.0)


def utc_label(seconds):
    """Return UTC ``seconds`` since the epoch as short ISO 8601 text (s), for messages."""
    try:
        moment = datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc)
    except (OverflowError, OSError, ValueError):
        return f'{seconds:.0f} s'
    return moment.isoformat(timespec='seconds').replace('+00:00', 'Z')


def parse_anchor(kept):
    """Return a kept anchor ``{'utc', 'steady', 'boot'}`` checked, or None if unsound."""
    if not isinstance(kept, dict):
        return None
    try:
        utc, steady = float(kept['utc']), float(kept['steady'])
        boot = str(kept.get('boot', ''))
    except (KeyError, TypeError, ValueError):
        return None
    if not (0.0 < utc < 1e11 and 0.0 <= steady < 1e10):
        return None
    return {'utc': utc, 'steady': steady, 'boot': boot}


class TrustedTime:
    """
    The UTC time to act on, from the wall clock, steady time and the system's sync state.

    Parameters
    ----------
    source : str
        ``trusted`` or ``system`` (:data:`CLOCK_SOURCES`).
    max_jump : float
        A change of the wall clock against steady time larger than this is a step, s.
    kept : dict, optional
        The anchor kept on disk from an earlier run (:meth:`anchor`).
    boot : str, optional
        This boot's id (``/proc/sys/kernel/random/boot_id``): steady time is comparable with a
        kept anchor's only within one boot.

    Attributes
    ----------
    now : float or None
        UTC s to act on after the last :meth:`update`; None: none can be told.
    trusted : bool
        Whether ``now`` is known (the wall clock believed now, or steady time since a time
        believed in this boot); False with a lower bound or with nothing.
    basis : str
        How ``now`` was found (for the logs and ``mission_state``).
    changes : list of (float, float)
        The last :data:`KEPT_CHANGES` steps of the time to act on against steady time (larger
        than ``max_jump``): the steady time of each, and UTC minus steady time before it, so
        that :meth:`utc_at` dates an earlier moment by the time acted on then.

    """

    def __init__(self, source=TRUSTED, max_jump=60.0, kept=None, boot=''):
        if source not in CLOCK_SOURCES:
            raise ValueError(f'clock_source must be one of {", ".join(CLOCK_SOURCES)}, got '
                             f'{source!r:.40}')
        if not max_jump > 0:
            raise ValueError(f'max_jump must be > 0 s, got {max_jump!r}')
        self.source = source
        self.max_jump = float(max_jump)
        self.boot = str(boot)
        self.kept = parse_anchor(kept)
        self.offset = None  # UTC minus steady, once trusted in this process
        self._wall_offset = None  # the wall clock minus steady at the last update
        self.now = None
        self.trusted = False
        self.basis = NONE
        self.changes = []
        self._mapping = None  # now minus steady at the last update

    def update(self, wall, steady, synchronised=False):
        """
        Take the wall clock (UTC s), steady time (s) and the sync state; return events.

        Returns
        -------
        list of dict
            ``{'event': 'clock_step' | 'clock_trusted' | 'clock_behind_kept', 'log':
            'warning' | 'info', 'text': ..., 'from': UTC s, 'to': UTC s}``: a step of the
            wall clock larger than ``max_jump`` (from what steady time expected to what it
            says), the first time it is believed, and a believed clock before the last trusted
            time kept.

        """
        events = self._update(wall, steady, synchronised)
        mapping = None if self.now is None else self.now - steady
        if mapping is not None and self._mapping is not None and \
                abs(mapping - self._mapping) > self.max_jump:
            self.changes.append((float(steady), self._mapping))
            del self.changes[:-KEPT_CHANGES]
        if mapping is not None:
            self._mapping = mapping
        return events

    def utc_at(self, then):
        """
        Return the UTC time acted on at steady time ``then`` (s), as of the last update.

        Across a step of the time to act on (a wall clock stepped under ``trusted``, the clock
        trusted after a lower bound) a moment before the step keeps the time it had then: a
        hold that started at 23:59:50 before a +600 s step is of that day, as its bag is. None
        when there is no time to act on.
        """
        for changed, mapping in self.changes:
            if then < changed:
                return then + mapping
        if self.now is None:
            return None
        return then + self._mapping

    def _update(self, wall, steady, synchronised):
        events = []
        wall_offset = wall - steady
        if self._wall_offset is not None and abs(wall_offset - self._wall_offset) > \
                self.max_jump:
            expected = steady + self._wall_offset
            events.append({'event': 'clock_step', 'log': 'warning', 'from': expected,
                           'to': wall, 'text': (
                               f'the wall clock stepped {wall - expected:+.0f} s: '
                               f'{utc_label(expected)} by steady time, {utc_label(wall)} now')})
        self._wall_offset = wall_offset
        believed = self.source == TRUSTED or bool(synchronised)
        if believed:
            if not self.trusted:
                events.append({'event': 'clock_trusted', 'log': 'info', 'from': self.now,
                               'to': wall, 'text': (
                                   f'wall clock trusted ({self.source}): {utc_label(wall)}'
                                   + (f', after planning from {self.basis} '
                                      f'({utc_label(self.now)})'
                                      if self.now is not None else ''))})
                floor = self._from_kept(steady)
                if floor is not None and wall < floor - self.max_jump:
                    events.append({'event': 'clock_behind_kept', 'log': 'warning',
                                   'from': floor, 'to': wall, 'text': (
                                       f'the trusted wall clock {utc_label(wall)} is '
                                       f'{floor - wall:.0f} s before the last trusted time '
                                       f'kept ({utc_label(floor)}): that one was wrong')})
            self.offset = wall_offset
            self.now, self.trusted, self.basis = wall, True, WALL
            return events
        if self.offset is not None:
            self.now, self.trusted, self.basis = steady + self.offset, True, SAME_BOOT
            return events
        floor = self._from_kept(steady)
        if floor is None:
            self.now, self.trusted, self.basis = None, False, NONE
        elif self.kept['boot'] and self.kept['boot'] == self.boot:
            self.offset = self.kept['utc'] - self.kept['steady']  # the same steady clock
            self.now, self.trusted, self.basis = floor, True, SAME_BOOT
        else:
            self.now, self.trusted, self.basis = floor, False, LOWER_BOUND
        return events

    def _from_kept(self, steady):
        """Return the time the kept anchor says now (exact in its boot, else a lower bound)."""
        kept = self.kept
        if kept is None:
            return None
        if kept['boot'] and kept['boot'] == self.boot and steady >= kept['steady']:
            return kept['utc'] + (steady - kept['steady'])
        return kept['utc'] + max(0.0, steady)  # booted after it: at least the time since boot

    def anchor(self, steady):
        """Return the anchor to keep on disk (a trusted time and its steady time), or None."""
        if self.offset is None:
            return None
        return {'utc': steady + self.offset, 'steady': steady, 'boot': self.boot}


__all__ = ['CLOCK_SOURCES', 'ClockSettings', 'KEPT_CHANGES', 'LOWER_BOUND', 'NONE', 'SAME_BOOT',
           'SYSTEM', 'TRUSTED', 'TrustedTime', 'WALL', 'parse_anchor', 'utc_label']
