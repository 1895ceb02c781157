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

"""The outbox: in order, numbered, bounded (oldest dropped and counted), and kill -9 proof."""

import signal
import subprocess
import sys

import pytest
from tether_mpc.io.outbox import Outbox


def payload(seq, dropped):
    return f'{seq}:{dropped}'.encode()


def test_messages_come_out_in_order_numbered_and_leave_only_when_removed(tmp_path):
    box = Outbox(tmp_path / 'o.sqlite3', capacity=100)
    ids = [box.append('tether/b/telemetry', payload)[0] for _ in range(5)]
    rows = box.pending(10)
    assert [row[1] for row in rows] == [1, 2, 3, 4, 5]
    assert [row[3] for row in rows] == [b'1:0', b'2:0', b'3:0', b'4:0', b'5:0']
    assert [row[0] for row in box.pending(2, after=ids[1])] == ids[2:4]
    box.remove(ids[:2] + [12345])  # an id no longer there is ignored
    assert [row[1] for row in box.pending(10)] == [3, 4, 5] and len(box) == 3


def test_a_full_outbox_drops_the_oldest_and_counts_them(tmp_path):
    box = Outbox(tmp_path / 'o.sqlite3', capacity=3)
    for _ in range(5):
        box.append('t', payload)
    assert [row[1] for row in box.pending(10)] == [3, 4, 5]
    assert box.dropped == 2
    assert box.pending(10)[-1][3] == b'5:2'  # each message knows how many were dropped


def test_numbers_and_sender_sequences_survive_a_reopen(tmp_path):
    box = Outbox(tmp_path / 'o.sqlite3', capacity=10)
    box.append('t', payload)
    box.take_sender_sequence('operator', 42)
    box.close()
    again = Outbox(tmp_path / 'o.sqlite3', capacity=10)
    assert again.append('t', payload)[1] == 2
    assert again.sender_sequences() == {'operator': 42}


def test_a_failed_build_stores_nothing_and_uses_no_number(tmp_path):
    box = Outbox(tmp_path / 'o.sqlite3', capacity=10)

    def broken(seq, dropped):
        raise ValueError('no')

    with pytest.raises(ValueError):
        box.append('t', broken)
    assert len(box) == 0 and box.append('t', payload)[1] == 1


WRITER = """
import os, signal, sys
from tether_mpc.io.outbox import Outbox
box = Outbox(sys.argv[1], capacity=1000)
for _ in range(50):
    box.append('tether/b/telemetry', lambda seq, dropped: b'x' * 200)
box.take_sender_sequence('operator', 7)
print('written', flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_what_append_returned_from_survives_kill_9(tmp_path):
    path = tmp_path / 'o.sqlite3'
    done = subprocess.run([sys.executable, '-c', WRITER, str(path)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == -signal.SIGKILL and 'written' in done.stdout
    box = Outbox(path, capacity=1000)
    assert [row[1] for row in box.pending(100)] == list(range(1, 51))
    assert box.sender_sequences() == {'operator': 7}
