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
The folder of one bag per cast on disk: ``<root>/<YYYY-MM-DD>/<HHMMSS>-plan<N>-n<SEQ>``.

Lists the casts' bags under a root with their sizes, and deletes the oldest to keep the total
within a bound (the rules are :mod:`tether_mpc.core.disk`'s: by sequence number, not by
date). Only folders named as the recorder names them are counted or deleted; anything else
under the root is left alone. The sequence number is kept in ``<root>/bag_sequence`` (written
atomically) as well as in the names, so that it never goes back, even when every bag was
deleted.
"""

import os
from pathlib import Path
import shutil

from ..core.disk import bag_key
from ..core.disk import bag_sequence
from ..core.disk import bags_to_delete
from ..core.disk import cast_bag_name
from ..core.disk import day_folder


def folder_size(path):
    """Return the bytes of the files under ``path`` (0 for what vanished meanwhile)."""
    total = 0
    for folder, _, files in os.walk(path):
        for name in files:
            try:
                total += os.lstat(os.path.join(folder, name)).st_size
            except OSError:
                pass
    return total


def cast_bags(root, sizes=True):
    """
    Return the casts' bags under ``root``, oldest first (by sequence number, not by date).

    Returns
    -------
    list of (key, Path, int)
        Each bag's age order (:func:`tether_mpc.core.disk.bag_key`), folder and size, bytes
        (0 with ``sizes`` False).

    """
    found = []
    root = Path(root)
    if not root.is_dir():
        return found
    for day in root.iterdir():
        if not day.is_dir() or day.is_symlink():
            continue
        for bag in day.iterdir():
            key = bag_key(day.name, bag.name)
            if key is not None and bag.is_dir() and not bag.is_symlink():
                found.append((key, bag, folder_size(bag) if sizes else 0))
    return sorted(found, key=lambda row: row[0])


SEQUENCE_FILE = 'bag_sequence'


def last_sequence(root):
    """Return the highest bag sequence number used under ``root`` (its file, its bags), or 0."""
    root = Path(root)
    highest = 0
    try:
        highest = int((root / SEQUENCE_FILE).read_text(encoding='ascii').strip()[:20])
    except (OSError, ValueError, UnicodeDecodeError):
        pass
    for _, path, _ in cast_bags(root, sizes=False):
        highest = max(highest, bag_sequence(path.name) or 0)
    return highest


def take_sequence(root):
    """
    Return the next bag sequence number under ``root``, kept in its file first.

    Raises
    ------
    OSError
        When the file cannot be written (a full disk): no bag could be written either.

    """
    root = Path(root)
    sequence = last_sequence(root) + 1
    temporary = root / f'.{SEQUENCE_FILE}.{os.getpid()}.tmp'
    with open(temporary, 'w', encoding='ascii') as stream:
        stream.write(f'{sequence}\n')
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, root / SEQUENCE_FILE)
    return sequence


def new_bag_path(root, seconds, plan, sequence=None, trusted=True):
    """
    Return a free bag folder for plan ``plan`` first heard at ``seconds`` (UTC, epoch).

    ``sequence`` (:func:`take_sequence`) orders it among the others; ``trusted`` False names
    it ``-untrusted`` (made before the clock was trusted: its date may be anything).
    """
    day = Path(root) / day_folder(seconds)
    taken = {p.name for p in day.iterdir()} if day.is_dir() else set()
    return day / cast_bag_name(seconds, plan, taken, sequence, trusted)


def enforce_total_size(root, max_bytes, current=None):
    """
    Delete the oldest casts' bags under ``root`` until they total at most ``max_bytes``.

    Parameters
    ----------
    root : str or Path
        The recorder's root folder.
    max_bytes : float
        The bound, bytes; 0: none.
    current : Path, optional
        The bag being written: counted, never deleted.

    Returns
    -------
    (list, int, list)
        The bags deleted as ``(Path, bytes)``, the total left, bytes, and the bags that could
        not be deleted as ``(Path, error text)``. A day folder left empty is removed too.

    """
    bags = cast_bags(root)
    current_key = None
    if current is not None:
        current = Path(current)
        current_key = next((key for key, path, _ in bags if path == current), None)
    doomed = set(bags_to_delete([(key, size) for key, _, size in bags], max_bytes,
                                current_key))
    deleted, failed = [], []
    total = sum(size for _, _, size in bags)
    for key, path, size in bags:
        if key not in doomed:
            continue
        try:
            shutil.rmtree(path)
        except OSError as error:
            failed.append((path, error.strerror or str(error)))
            continue
        deleted.append((path, size))
        total -= size
        try:
            path.parent.rmdir()  # only when empty
        except OSError:
            pass
    return deleted, total, failed
