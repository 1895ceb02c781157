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
The store-and-forward outbox: the buoy's messages kept on disk until the broker has them.

One SQLite file in WAL mode with ``synchronous=FULL``: a message :meth:`Outbox.append` returns
from is on disk (a ``kill -9`` or a power cut after it loses nothing), and is removed only by
:meth:`Outbox.remove`, when the broker has acknowledged it (MQTT QoS 1 PUBACK). The same file
keeps the buoy's sequence counter (each message's ``seq`` is given in the transaction that
stores it, so no number is used twice or skipped across a restart) and the newest command
sequence number taken from each sender ashore (replays stay refused across a restart).
Bounded: past ``capacity`` messages the oldest are dropped first, and counted.
"""

import os
import sqlite3
import threading

_SCHEMA = """
CREATE TABLE IF NOT EXISTS outbox (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    seq INTEGER NOT NULL,
    topic TEXT NOT NULL,
    payload BLOB NOT NULL,
    retain INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS senders (sender TEXT PRIMARY KEY, seq INTEGER NOT NULL);
"""


class Outbox:
    """
    Messages waiting for the broker, oldest first, on disk.

    Parameters
    ----------
    path : str
        The SQLite file (made, with its folder, if missing).
    capacity : int
        Most messages kept; past it the oldest are dropped (and counted in :attr:`dropped`).

    """

    def __init__(self, path, capacity):
        if capacity < 1:
            raise ValueError(f'outbox capacity must be at least 1, got {capacity}')
        self.path = str(path)
        self.capacity = int(capacity)
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        # The acknowledgements arrive on the MQTT thread: one lock for every use.
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
        self._db.execute('PRAGMA journal_mode=WAL')
        self._db.execute('PRAGMA synchronous=FULL')
        self._db.executescript(_SCHEMA)

    def close(self):
        """Close the file (everything is on disk already)."""
        with self._lock:
            self._db.close()

    def _meta(self, key):
        row = self._db.execute('SELECT value FROM meta WHERE key = ?', (key,)).fetchone()
        return row[0] if row else 0

    def _set_meta(self, key, value):
        self._db.execute('INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)', (key, value))

    @property
    def last_seq(self):
        """Return the newest sequence number given (0 before the first)."""
        with self._lock:
            return self._meta('seq')

    @property
    def dropped(self):
        """Return how many messages were dropped, oldest first, because the outbox was full."""
        with self._lock:
            return self._meta('dropped')

    def __len__(self):
        with self._lock:
            return self._db.execute('SELECT COUNT(*) FROM outbox').fetchone()[0]

    def append(self, topic, build, retain=False):
        """
        Store one message, numbered with the next sequence number; return ``(id, seq)``.

        Parameters
        ----------
        topic : str
            Its MQTT topic.
        build : callable
            ``build(seq, dropped)`` returns the payload (bytes) carrying that number.
        retain : bool
            Whether the broker keeps it as the topic's last message.

        """
        with self._lock:
            self._db.execute('BEGIN IMMEDIATE')
            try:
                seq = self._meta('seq') + 1
                count = self._db.execute('SELECT COUNT(*) FROM outbox').fetchone()[0]
                dropped = self._meta('dropped')
                excess = count + 1 - self.capacity
                if excess > 0:
                    self._db.execute('DELETE FROM outbox WHERE id IN (SELECT id FROM outbox '
                                     'ORDER BY id LIMIT ?)', (excess,))
                    dropped += excess
                    self._set_meta('dropped', dropped)
                payload = bytes(build(seq, dropped))
                cursor = self._db.execute(
                    'INSERT INTO outbox (seq, topic, payload, retain) VALUES (?, ?, ?, ?)',
                    (seq, topic, payload, int(bool(retain))))
                self._set_meta('seq', seq)
                self._db.execute('COMMIT')
            except BaseException:
                self._db.execute('ROLLBACK')
                raise
            return cursor.lastrowid, seq

    def pending(self, limit, after=0):
        """Return up to ``limit`` ``(id, seq, topic, payload, retain)`` past id ``after``."""
        with self._lock:
            return [(row[0], row[1], row[2], bytes(row[3]), bool(row[4]))
                    for row in self._db.execute(
                        'SELECT id, seq, topic, payload, retain FROM outbox WHERE id > ? '
                        'ORDER BY id LIMIT ?', (after, int(limit)))]

    def remove(self, ids):
        """Remove messages the broker has acknowledged (ids no longer there are ignored)."""
        ids = list(ids)
        if not ids:
            return
        with self._lock:
            self._db.execute('BEGIN IMMEDIATE')
            self._db.executemany('DELETE FROM outbox WHERE id = ?', [(i,) for i in ids])
            self._db.execute('COMMIT')

    def sender_sequences(self):
        """Return ``{sender: newest command seq taken}``."""
        with self._lock:
            return dict(self._db.execute('SELECT sender, seq FROM senders'))

    def take_sender_sequence(self, sender, seq):
        """Store ``seq`` as the newest command taken from ``sender`` (on disk when it returns)."""
        with self._lock:
            self._db.execute('INSERT OR REPLACE INTO senders (sender, seq) VALUES (?, ?)',
                             (sender, int(seq)))
