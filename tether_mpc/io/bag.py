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
Rosbag2 bags written and read with the ``rosbags`` library (no ROS needed).

:class:`BagWriter` keeps a bag readable while it is being written: every ``flush`` closes the
pending MCAP chunk and ends the file with a valid footer (the next chunk overwrites it), or
commits the SQLite transaction, and rewrites ``metadata.yaml``. A recorder killed with SIGKILL
therefore leaves a bag that opens, missing only what came after the last flush.

A write that fails (a full disk: ``ENOSPC``) stops the bag where the last complete flush left
it: the MCAP file is cut back to that flush's end, which is written again in place, and
``metadata.yaml`` stays the one of that flush; later writes raise :class:`BagWriteError`.
"""

from contextlib import contextmanager
import os
from pathlib import Path
import sqlite3
import struct

from rosbags.rosbag2 import Reader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer
from rosbags.typesys import get_typestore
from rosbags.typesys import Stores
import yaml

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION = 8  # what rosbag2 on Jazzy writes and reads
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

# An MCAP data-end record (no CRC) and a footer with no summary, then the closing magic.
_MCAP_END = (bytes([0x0F]) + struct.pack('<QI', 4, 0) +
             bytes([0x02]) + struct.pack('<QQQI', 20, 0, 0, 0) + b'\x89MCAP0\r\n')


class BagWriteError(Exception):
    """The bag cannot be written any more; the message says why and what it keeps."""


class BagWriter:
    """
    A rosbag2 bag being recorded; readable from the start (an empty bag until the first write).

    Parameters
    ----------
    path : str or Path
        Bag folder to create (must not exist).
    storage : str
        ``'mcap'`` (default) or ``'sqlite3'``.

    """

    def __init__(self, path, storage='mcap'):
        if storage not in STORAGES:
            raise ValueError(f'storage must be one of {", ".join(STORAGES)}, got {storage!r}')
        self.path = Path(path)
        self.storage = storage
        self.writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        self.writer.open()
        self.connections = {}
        self._end = None  # where the provisional MCAP end sits, to be overwritten
        self._file = self.writer.storage.path
        self._kept_end = None  # the MCAP end of the last flush that fully reached the disk
        self.kept = 0  # messages in the bag as that flush left it
        self.failure = None  # the error that stopped the writing, or None
        self.flush()

    @contextmanager
    def _guard(self):
        if self.failure is not None:
            raise BagWriteError(self._reason())
        try:
            yield
        except (OSError, sqlite3.Error) as error:
            self._stop(error)
            raise BagWriteError(self._reason()) from None

    def _reason(self):
        return (f'cannot write bag {self.path}: {self.failure}; it keeps the {self.kept} '
                'message(s) of its last flush')

    def _stop(self, error):
        """Abandon the writer; leave the files as the last complete flush left them."""
        self.failure = error
        if self.writer.storage is not None:
            try:
                self.writer.abort()  # its buffered bytes may or may not reach the file
            except (OSError, sqlite3.Error):
                pass
        for temporary in self.path.glob('*.tmp'):
            temporary.unlink(missing_ok=True)
        if self.storage == 'mcap' and self._kept_end is not None:
            # Overwritten in place, then cut: no block has to be found on a full disk.
            try:
                descriptor = os.open(self._file, os.O_WRONLY)
                try:
                    os.pwrite(descriptor, _MCAP_END, self._kept_end)
                    os.ftruncate(descriptor, self._kept_end + len(_MCAP_END))
                finally:
                    os.close(descriptor)
            except OSError as cut:
                self.failure = f'{error}, and it could not be cut back to its last flush: {cut}'

    def add_topic(self, topic, type_name, qos=()):
        """Register ``topic`` (absolute name) of ``type_name`` (``pkg/msg/Name``)."""
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(
                topic, type_name, typestore=TYPESTORE, offered_qos_profiles=list(qos))
        return self.connections[topic]

    def write(self, topic, timestamp_ns, data):
        """Write one serialized (CDR) message received at ``timestamp_ns``."""
        with self._guard():
            self._reopen_end()
            self.writer.write(self.connections[topic], int(timestamp_ns), data)

    def _reopen_end(self):
        if self._end is not None:
            self.writer.storage.bio.seek(self._end)
            self._end = None

    def flush(self):
        """
        Make everything written so far readable by a fresh reader, even after a kill.

        Raises
        ------
        BagWriteError
            The bag cannot be written (the disk is full); it keeps the last complete flush.

        """
        with self._guard():
            storage = self.writer.storage
            if self.storage == 'mcap':
                self._reopen_end()
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                end = storage.bio.tell()
                storage.bio.write(_MCAP_END)
                storage.bio.flush()
                self._end = end
            else:
                storage.conn.commit()
            self._write_metadata()
        self._kept_end = self._end
        self.kept = sum(self.writer.counts.values())

    def _write_metadata(self):
        w = self.writer
        count = sum(w.counts.values())
        start = w.min_timestamp if count else 0
        duration = max(0, w.max_timestamp - w.min_timestamp) if count else 0
        name = w.storage.path.name
        info = {
            'version': w.version, 'storage_identifier': self.storage,
            'relative_file_paths': [name], 'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': count,
            'topics_with_message_count': [{
                'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                   'serialization_format': 'cdr', 'offered_qos_profiles': '',
                                   'type_description_hash': c.digest},
                'message_count': w.counts[c.id]} for c in w.connections],
            'compression_format': '', 'compression_mode': '',
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': None, 'ros_distro': 'rosbags'}
        temporary = self.path / 'metadata.yaml.tmp'
        temporary.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}))
        temporary.replace(self.path / 'metadata.yaml')

    def close(self):
        """Finish the bag: full MCAP summary (or SQLite commit) and final metadata.yaml."""
        if self.failure is not None:
            return  # already left as its last complete flush
        with self._guard():
            self._reopen_end()
            self.writer.close()


def open_bag(path):
    """
    Return a rosbags Reader of the bag at ``path``, its metadata read first by our own loader.

    rosbags parses ``metadata.yaml`` with a loader that would expand a YAML alias bomb; the
    package's bounded one refuses it (ValueError) before rosbags sees the file.
    """
    from .params import load_yaml_text  # the one bounded YAML loader of the package
    from .params import read_text
    load_yaml_text(read_text(Path(path) / 'metadata.yaml', 'bag metadata', error=ValueError),
                   f'{path}: bag metadata', error=ValueError)
    return Reader(path)


def read_bag(path, topics=None):
    """
    Read a bag's messages, deserialized.

    Parameters
    ----------
    path : str or Path
        Bag folder.
    topics : iterable of str, optional
        Absolute topic names to read; all by default.

    Returns
    -------
    dict
        ``{topic: [(receive_time_s, message), ...]}`` in time order; messages are the
        rosbags typestore's dataclasses (same field names as the ROS messages).

    """
    out = {}
    with open_bag(path) as reader:
        connections = [c for c in reader.connections
                       if topics is None or c.topic in set(topics)]
        for connection, timestamp, data in reader.messages(connections=connections):
            message = TYPESTORE.deserialize_cdr(data, connection.msgtype)
            out.setdefault(connection.topic, []).append((timestamp * 1e-9, message))
    return out


def raw_messages(path, topics=None):
    """Yield ``(topic, type_name, timestamp_ns, cdr_bytes)`` of a bag in time order."""
    with open_bag(path) as reader:
        connections = [c for c in reader.connections
                       if topics is None or c.topic in set(topics)]
        for connection, timestamp, data in reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, timestamp, bytes(data)
