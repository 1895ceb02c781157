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
What a node must remember across a restart, kept on disk so that no power cut half-writes it.

One small JSON file per node (``<state_dir>/<name>.json``), written whole each time:
the text goes to a temporary file in the same folder, is flushed and ``fsync``-ed, renamed over
the old file (atomic on POSIX) and the folder ``fsync``-ed, so after a crash or a power cut the
file is either the old one or the new one, never a mix. Each file carries a format version
and a SHA-256 of its content: a file cut short, edited or damaged is refused by
:func:`read_state` with the reason (and moved aside as ``<name>.json.bad`` for a person to
look at), never half-believed.
"""

import hashlib
import json
import math
import os
from pathlib import Path

FORMAT = 1
# A real file is a few hundred bytes; the bound keeps a damaged one from filling memory.
MAX_BYTES = 1024 * 1024


class StateError(ValueError):
    """A state file that cannot be believed: cut short, damaged, or not ours."""


def _digest(body):
    return hashlib.sha256(body.encode('utf-8')).hexdigest()


def _body(data):
    return json.dumps(data, sort_keys=True, allow_nan=False, separators=(',', ':'))


def write_state(path, data):
    """
    Write ``data`` (a JSON-able dict) to ``path`` atomically and durably.

    Raises
    ------
    OSError
        If the folder cannot be written (the old file, if any, is left as it was).
    ValueError
        If ``data`` is not a dict of JSON values (NaN and infinity included).

    """
    if not isinstance(data, dict):
        raise ValueError('state must be a dict')
    body = _body(data)
    text = json.dumps({'format': FORMAT, 'sha256': _digest(body), 'state': json.loads(body)},
                      sort_keys=True, separators=(',', ':')) + '\n'
    path = Path(path)
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    temporary = folder / f'.{path.name}.{os.getpid()}.tmp'
    with open(temporary, 'w', encoding='utf-8') as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, path)
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)  # the rename itself survives a power cut
    finally:
        os.close(descriptor)


def parse_state(text):
    """Return the state dict held by a state file's ``text``; raise StateError if damaged."""
    try:
        outer = json.loads(text)
    except (ValueError, RecursionError):
        raise StateError('not JSON (cut short or damaged)') from None
    if not isinstance(outer, dict) or set(outer) != {'format', 'sha256', 'state'}:
        raise StateError('not a tether_mpc state file')
    if outer['format'] != FORMAT:
        raise StateError(f'format {outer["format"]!r:.20} (this version reads {FORMAT})')
    state = outer['state']
    if not isinstance(state, dict):
        raise StateError('its state is not a mapping')
    try:
        body = _body(state)
    except ValueError:
        raise StateError('it holds a number that is not finite') from None
    if _digest(body) != outer['sha256']:
        raise StateError('its checksum does not match (damaged or edited)')
    return state


def read_state(path):
    """
    Read the state kept in ``path``.

    Returns
    -------
    tuple
        ``(state, problem)``: the dict and None when the file is sound; ``(None, None)``
        when there is none (a first start); ``(None, reason)`` when it cannot be believed:
        it is then renamed ``<name>.bad`` (replacing an older one) so the next start does
        not read it again, and the reason says so.

    """
    path = Path(path)
    try:
        with open(path, 'rb') as stream:
            data = stream.read(MAX_BYTES + 1)
    except FileNotFoundError:
        return None, None
    except OSError as error:
        return None, f'cannot read {path}: {error.strerror}'
    try:
        if len(data) > MAX_BYTES:
            raise StateError(f'larger than {MAX_BYTES} bytes')
        try:
            text = data.decode('utf-8')
        except UnicodeDecodeError:
            raise StateError('not UTF-8 text') from None
        return parse_state(text), None
    except StateError as error:
        aside = path.with_name(path.name + '.bad')
        try:
            os.replace(path, aside)
            kept = f'moved to {aside.name}'
        except OSError:
            kept = 'left in place'
        return None, f'state file {path} refused: {error} ({kept})'


class StateFile:
    """
    One node's state file, ``<folder>/<name>.json``; no folder keeps nothing.

    Parameters
    ----------
    folder : str
        The state folder (``state_dir``); empty: nothing is read or written.
    name : str
        The node's name (one file per node, so no two processes write one file).

    """

    def __init__(self, folder, name):
        self.path = Path(folder) / f'{name}.json' if folder else None
        self.written = None  # the state last written, to skip writing it again

    @property
    def enabled(self):
        """Return whether a folder was given."""
        return self.path is not None

    def read(self):
        """Return ``(state, problem)`` as :func:`read_state` does; ``(None, None)`` if disabled."""
        if self.path is None:
            return None, None
        state, problem = read_state(self.path)
        self.written = state
        return state, problem

    def write(self, state):
        """
        Write ``state`` unless it is what was last written; return an error text or None.

        An ``OSError`` (a full or read-only disk) is returned, not raised: the winch must go
        on, and the caller says so.
        """
        if self.path is None or state == self.written:
            return None
        try:
            write_state(self.path, state)
        except OSError as error:
            return f'cannot write {self.path}: {error.strerror or error}'
        self.written = json.loads(_body(state))
        return None


def finite_or_none(value):
    """Return ``value`` as a float if it is a finite number (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


__all__ = ['FORMAT', 'StateError', 'StateFile', 'finite_or_none', 'parse_state', 'read_state',
           'write_state']
