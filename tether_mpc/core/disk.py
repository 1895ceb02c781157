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
The disk rules of the recorder's one bag per cast: names, the size bound, the free-space floor.

Pure functions and small state machines, every time and size passed in, so that a test fakes
the clock and the free space. The recorder (``split`` ``cast``) writes each cast's bag to
``<root>/<YYYY-MM-DD>/<HHMMSS>-plan<N>-n<SEQ>`` (the UTC date and time the cast was first
heard, the planner's plan number, and the buoy's bag sequence number: one more than any bag
before it, kept under the root, so never reused); a bag made before the clock was trusted ends
``-untrusted``: its date and time may be anything. Bags are ordered by their sequence number,
never by the date in their names (a clock at 2000 or a year ahead names them wrong); bags of the
older naming, ``<HHMMSS>-plan<N>`` (``-2``, ``-3`` ... when taken), come before every numbered
one and among themselves by their names:

- :class:`CastSplitter`: which ``cast_state`` starts a new bag. A plan with a new number
  starts one, but for a resumed plan (``source`` ending ``(resumed)``: what is left of a cast a
  safety hold paused), which goes on in the bag of its cast. The bag of a cast that ended
  (``done``) is closed ``tail`` s later, if no new plan came first; between casts nothing is
  recorded. A recorder that starts mid-cast records the rest of it (and, within ``tail`` of
  a cast's end, the rest of its tail: ``plan_end`` is steady time, shared on the machine). A
  ``waiting`` state (a planner that started again) ends the current cast: its next plan
  starts a new bag even under the same number.
- :func:`bags_to_delete`: the size bound; the oldest bags first until the total is within it,
  never the bag being written.
- :class:`FreeSpaceGate`: the free-space floor, with a margin above it before recording
  starts again.
"""

import datetime
import re

from .cast_state import PAUSED
from .cast_state import RESUMED
from .trajectory import DONE
from .trajectory import HOLDING
from .trajectory import MOVING
from .trajectory import WAITING

MB = 1024 * 1024  # bytes in one of the parameters' MB
DAY_PATTERN = re.compile(r'^\d{4}-\d{2}-\d{2}$')
BAG_PATTERN = re.compile(r'^(\d{6})-plan(\d+)(?:-(\d+))?$')
NUMBERED_PATTERN = re.compile(r'^(\d{6})-plan(\d+)-n(\d+)(-untrusted)?(?:-(\d+))?$')
UNTRUSTED = '-untrusted'
START = 'start'
CLOSE = 'close'
STOP = 'stop'
RESUME = 'resume'


def utc(seconds):
    """Return ``seconds`` since the Unix epoch as an aware UTC datetime."""
    return datetime.datetime.fromtimestamp(float(seconds), datetime.timezone.utc)


def day_folder(seconds):
    """Return the day folder's name, ``YYYY-MM-DD``, of ``seconds`` since the epoch (UTC)."""
    return utc(seconds).strftime('%Y-%m-%d')


def cast_bag_name(seconds, plan, taken=(), sequence=None, trusted=True):
    """
    Return the name of a cast's bag, ``HHMMSS-plan<N>[-n<SEQ>[-untrusted]]``, not in ``taken``.

    Parameters
    ----------
    seconds : float
        When the cast was first heard, s since the Unix epoch (its UTC time of day is used).
    plan : int
        The planner's plan number, >= 0.
    taken : collection of str, optional
        Names already used in the day folder; ``-2``, ``-3`` ... is appended until free.
    sequence : int, optional
        The bag's sequence number (what orders the bags); None: the older naming.
    trusted : bool, optional
        Whether the clock was trusted (False: the name ends ``-untrusted``).

    """
    if isinstance(plan, bool) or not isinstance(plan, int) or plan < 0:
        raise ValueError(f'plan must be a whole number >= 0, got {plan!r:.40}')
    base = f'{utc(seconds).strftime("%H%M%S")}-plan{plan}'
    if sequence is not None:
        if isinstance(sequence, bool) or not isinstance(sequence, int) or sequence < 1:
            raise ValueError(f'sequence must be a whole number >= 1, got {sequence!r:.40}')
        base += f'-n{sequence:06d}' + ('' if trusted else UNTRUSTED)
    name, count = base, 1
    while name in taken:
        count += 1
        name = f'{base}-{count}'
    return name


def bag_key(day, name):
    """
    Return the age order of the bag ``<day>/<name>``, or None when it is not a cast's bag.

    Keys sort oldest first: numbered bags by their sequence number alone (whatever their day
    and time say), after every bag of the older naming, which sort by day, time of day, then
    the ``-N`` suffix of a name taken twice in the same second. Folders of other names are
    never the recorder's to delete.
    """
    if not DAY_PATTERN.match(day):
        return None
    numbered = NUMBERED_PATTERN.match(name)
    if numbered is not None:
        return (1, int(numbered.group(3)), int(numbered.group(5) or 1))
    found = BAG_PATTERN.match(name)
    if found is None:
        return None
    return (0, day, found.group(1), int(found.group(3) or 1), int(found.group(2)))


def bag_sequence(name):
    """Return the sequence number of a bag's name, or None (the older naming, not a bag)."""
    numbered = NUMBERED_PATTERN.match(name)
    return int(numbered.group(3)) if numbered else None


def bags_to_delete(bags, max_bytes, current=None):
    """
    Return the bags to delete so that the total is within ``max_bytes``, oldest first.

    Parameters
    ----------
    bags : iterable of (key, int)
        Each bag's age order (:func:`bag_key`, or any sortable key: smaller is older) and its
        size, bytes.
    max_bytes : float
        The bound on the total, bytes; 0 or less: no bound.
    current : key, optional
        The bag being written: counted in the total, never deleted.

    Returns
    -------
    list
        Keys of the bags to delete, oldest first. When deleting every other bag is not enough
        (the current one alone is over the bound), every other bag.

    """
    bags = sorted(bags)
    if max_bytes <= 0:
        return []
    total = sum(size for _, size in bags)
    doomed = []
    for key, size in bags:
        if total <= max_bytes:
            break
        if key == current:
            continue
        doomed.append(key)
        total -= size
    return doomed


class FreeSpaceGate:
    """
    The free-space floor: recording stops below ``floor``, starts again above floor + margin.

    Parameters
    ----------
    floor : float
        Free space below which nothing is recorded, bytes; 0: no floor.
    margin : float
        How far above the floor the free space must come back before recording starts again,
        bytes (so that a disk hovering at the floor does not open and close bags).

    """

    def __init__(self, floor, margin):
        if floor < 0 or margin < 0:
            raise ValueError(f'floor and margin must be >= 0, got {floor!r}, {margin!r}')
        self.floor = float(floor)
        self.margin = float(margin)
        self.open = True
        self.free = None  # the last free space heard, bytes

    def update(self, free):
        """
        Take the free space now (bytes); return :data:`STOP`, :data:`RESUME` or None.

        STOP: it has fallen below the floor (close the bag); RESUME: it is back above the
        floor plus the margin (record again, from the next cast).
        """
        self.free = float(free)
        if self.open and self.floor > 0 and self.free < self.floor:
            self.open = False
            return STOP
        if not self.open and self.free >= self.floor + self.margin:
            self.open = True
            return RESUME
        return None

    @property
    def resume_at(self):
        """Free space at which recording starts again, bytes."""
        return self.floor + self.margin


class CastSplitter:
    """
    Which cast states start a cast's bag, and when the bag of an ended cast is closed.

    The caller says whether a bag is open (:meth:`opened`, :meth:`closed`); a ``START`` it
    does not act on (below the free-space floor) leaves that cast unrecorded.

    Parameters
    ----------
    tail : float
        How long the bag of a cast goes on after the cast is ``done``, s (steady time).

    """

    def __init__(self, tail):
        if not tail >= 0:
            raise ValueError(f'tail must be >= 0 s, got {tail!r}')
        self.tail = float(tail)
        self.plan = None  # the plan number of the cast being recorded (or last seen)
        self.recording = False
        self.seen = False  # any cast state heard yet
        self.done_since = None  # steady s at which the recorded cast was first seen done

    def update(self, state, now):
        """
        Take a checked cast state (``parse_cast_state``) at steady ``now``; return an action.

        Returns
        -------
        str or None
            :data:`START` (close any bag, start the bag of plan ``self.plan``) or None.

        """
        name, plan = state['state'], state['plan']
        first, self.seen = not self.seen, True
        if name == WAITING:
            self.plan, self.done_since = None, None  # the next plan is a new cast
            return None
        if plan == self.plan:
            if name == DONE:
                self.done_since = now if self.done_since is None else self.done_since
            else:
                self.done_since = None
            return None
        self.plan = plan
        self.done_since = now if name == DONE else None
        if state['source'].endswith(RESUMED) and not first:
            return None  # the rest of the same cast: in its bag, if it has one
        if name == DONE and first:
            # Ended before the recorder heard it: only what is left of its tail is recorded.
            ended = state.get('plan_end', now)
            if now - ended >= self.tail:
                return None
            self.done_since = ended
        if name in (MOVING, HOLDING, PAUSED, DONE):
            return START
        return None

    def tick(self, now):
        """Return :data:`CLOSE` when the recorded cast ended ``tail`` s ago, else None."""
        if self.recording and self.done_since is not None and now - self.done_since >= self.tail:
            return CLOSE
        return None

    def opened(self):
        """Note that the caller opened the bag of the cast."""
        self.recording = True

    def closed(self):
        """Note that the caller closed the bag (cast ended, free-space floor, shutdown)."""
        self.recording = False
