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
What the system says of its clock: whether it is synchronised, and which boot this is.

:func:`clock_synchronised` is what ``timedatectl show -p NTPSynchronized`` reports, read
without a D-Bus call: ``/run/systemd/timesync/synchronized`` (systemd-timesyncd, since v239),
else the kernel's ``adjtimex`` state, which systemd-timesyncd, chrony and ntpd all set (not
``TIME_ERROR``: synchronised). :func:`boot_id` names this boot, for steady time
(``CLOCK_MONOTONIC``) is comparable only within one.
"""

import ctypes
import os

SYNCHRONIZED_MARKER = '/run/systemd/timesync/synchronized'
BOOT_ID = '/proc/sys/kernel/random/boot_id'
TIME_ERROR = 5  # adjtimex: the clock is not synchronised
_TIMEX_BYTES = 512  # more than struct timex on any Linux (modes 0: read only)


def adjtimex_synchronised():
    """Return whether the kernel's ``adjtimex`` says synchronised (None when unreadable)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        state = libc.adjtimex(ctypes.create_string_buffer(_TIMEX_BYTES))
    except (OSError, AttributeError):
        return None
    if state < 0:
        return None
    return state != TIME_ERROR


def clock_synchronised(marker=SYNCHRONIZED_MARKER):
    """Return whether the system clock is synchronised (False when it cannot be told)."""
    if os.path.exists(marker):
        return True
    return bool(adjtimex_synchronised())


def boot_id(path=BOOT_ID):
    """Return this boot's id, '' when it cannot be read."""
    try:
        with open(path, encoding='ascii') as stream:
            return stream.read(64).strip()
    except (OSError, UnicodeDecodeError):
        return ''


__all__ = ['adjtimex_synchronised', 'boot_id', 'clock_synchronised']
