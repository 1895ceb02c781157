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

"""State files: written whole or not at all, and a damaged one refused, never half-believed."""

import os

import pytest
from tether_mpc.io import state_store
from tether_mpc.io.state_store import read_state
from tether_mpc.io.state_store import StateFile
from tether_mpc.io.state_store import write_state


def test_a_state_written_is_read_back(tmp_path):
    write_state(tmp_path / 'a.json', {'cable_out': 3.25, 'latches': ['operator stop']})
    assert read_state(tmp_path / 'a.json') == ({'cable_out': 3.25,
                                                'latches': ['operator stop']}, None)


def test_no_file_is_a_first_start_not_a_problem(tmp_path):
    assert read_state(tmp_path / 'none.json') == (None, None)


@pytest.mark.parametrize('keep', [0, 1, 10, -2])
def test_a_file_cut_short_is_refused_and_moved_aside(tmp_path, keep):
    path = tmp_path / 'stepper_pfm.json'
    write_state(path, {'cable_out': 3.25})
    text = path.read_bytes()
    path.write_bytes(text[:keep] if keep >= 0 else text[:keep - 1])
    state, problem = read_state(path)
    assert state is None
    assert 'refused' in problem and 'stepper_pfm.json.bad' in problem
    assert not path.exists() and (tmp_path / 'stepper_pfm.json.bad').exists()
    assert read_state(path) == (None, None)  # read once: the next start does not trip again


def test_an_edited_value_fails_the_checksum(tmp_path):
    path = tmp_path / 'a.json'
    write_state(path, {'cable_out': 3.25})
    path.write_text(path.read_text().replace('3.25', '0.25'))
    state, problem = read_state(path)
    assert state is None and 'checksum' in problem


def test_a_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / 'a.json'
    write_state(path, {'n': 1})

    def fail(*args):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(state_store.os, 'replace', fail)
    with pytest.raises(OSError):
        write_state(path, {'n': 2})
    monkeypatch.undo()
    assert read_state(path) == ({'n': 1}, None)


def test_not_finite_numbers_are_refused_before_writing(tmp_path):
    with pytest.raises(ValueError):
        write_state(tmp_path / 'a.json', {'x': float('nan')})
    assert not (tmp_path / 'a.json').exists()


def test_state_file_writes_only_changes_and_reports_disk_errors(tmp_path, monkeypatch):
    store = StateFile(str(tmp_path / 'state'), 'mission')
    assert store.read() == (None, None)
    assert store.write({'n': 1}) is None
    mtime = os.stat(store.path).st_mtime_ns
    assert store.write({'n': 1}) is None and os.stat(store.path).st_mtime_ns == mtime

    def full(*args):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(state_store, 'write_state', full)
    assert store.write({'n': 2}) == f'cannot write {store.path}: No space left on device'
    monkeypatch.undo()
    assert store.write({'n': 2}) is None and store.read() == ({'n': 2}, None)


def test_no_folder_keeps_nothing():
    store = StateFile('', 'mission')
    assert not store.enabled and store.read() == (None, None) and store.write({'n': 1}) is None
