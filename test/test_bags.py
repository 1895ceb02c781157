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

"""Bags written and read without ROS."""

import subprocess

import pytest
from tether_mpc.io.bag import BagWriteError
from tether_mpc.io.bag import BagWriter
from tether_mpc.io.bag import read_bag
from tether_mpc.io.bag import TYPESTORE

FLOAT64 = 'std_msgs/msg/Float64'
# mcap is an optional test dependency (requirements/test.txt; it has no rosdep key).
MCAP_MISSING = ('mcap, the MCAP reader independent of rosbags that checks the bags, is not '
                'installed (pip install -r requirements/test.txt)')


def make_mcap_reader():
    """Return ``mcap.reader.make_reader``; skip the test, saying why, without mcap."""
    return pytest.importorskip('mcap.reader', reason=MCAP_MISSING).make_reader


def _serialized(value):
    return TYPESTORE.serialize_cdr(TYPESTORE.types[FLOAT64](data=float(value)), FLOAT64)


def _mcap_values(bag):
    files = list(bag.glob('*.mcap'))
    assert len(files) == 1
    with open(files[0], 'rb') as stream:
        reader = make_mcap_reader()(stream)
        return [(channel.topic, message.log_time)
                for _, channel, message in reader.iter_messages()]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_bag_is_readable_after_each_flush_and_complete_after_close(tmp_path, storage):
    if storage == 'mcap':
        make_mcap_reader()  # checked by a second reader: skipped first without it
    bag = tmp_path / 'bag'
    writer = BagWriter(bag, storage)
    writer.add_topic('/depth', FLOAT64)
    for i in range(100):
        writer.write('/depth', 10 ** 9 + i * 10 ** 7, _serialized(i))
        if i == 59:
            writer.flush()
    # As a SIGKILL would leave it: everything up to the last flush, nothing after.
    seen = read_bag(bag)['/depth']
    assert [m.data for _, m in seen] == list(range(60))
    if storage == 'mcap':
        assert len(_mcap_values(bag)) == 60  # an independent reader agrees
    writer.flush()
    writer.write('/depth', 3 * 10 ** 9, _serialized(100))
    writer.close()
    seen = read_bag(bag)['/depth']
    assert len(seen) == 101 and seen[0][0] == pytest.approx(1.0) and seen[-1][1].data == 100
    if storage == 'mcap':
        assert len(_mcap_values(bag)) == 101


def test_a_bag_refuses_an_existing_folder_and_an_unknown_storage(tmp_path):
    with pytest.raises(ValueError, match='storage'):
        BagWriter(tmp_path / 'a', 'hdf5')
    (tmp_path / 'b').mkdir()
    with pytest.raises(Exception, match='exists'):
        BagWriter(tmp_path / 'b')


@pytest.fixture
def small_disk(tmp_path):
    """Mount a 300 KB filesystem (tmpfs), unmounted after the test; skip where refused."""
    folder = tmp_path / 'disk'
    folder.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=300k', 'tmpfs', str(folder)],
                             capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a small tmpfs here: {mounted.stderr.decode().strip()}')
    yield folder
    subprocess.run(['umount', '--lazy', str(folder)], check=True)  # even if a file is open


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_full_disk_leaves_the_bag_as_its_last_flush_left_it(small_disk, storage):
    if storage == 'mcap':
        make_mcap_reader()  # checked by a second reader: skipped first without it
    bag = small_disk / 'bag'
    writer = BagWriter(bag, storage)
    writer.add_topic('/depth', FLOAT64)
    written = 0
    with pytest.raises(BagWriteError) as failure:
        while written < 10 ** 6:  # 300 KB hold a few thousand; the bound only ends a bug
            writer.write('/depth', 10 ** 9 + written * 10 ** 7, _serialized(written))
            written += 1
            if written % 200 == 0:
                writer.flush()
    flushed = written - written % 200  # the disk filled after this many had been flushed
    reason = str(failure.value)
    assert ('No space left' in reason or 'disk is full' in reason) and str(bag) in reason
    assert f'keeps the {writer.kept} message' in reason
    assert 0 < writer.kept <= flushed and writer.kept % 200 == 0
    with pytest.raises(BagWriteError):
        writer.write('/depth', 0, _serialized(0))  # stopped for good: nothing half-written
    writer.close()  # no-op: the bag stays as it was kept
    assert [m.data for _, m in read_bag(bag)['/depth']] == list(range(writer.kept))
    if storage == 'mcap':
        assert len(_mcap_values(bag)) == writer.kept  # an independent reader agrees


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_disk_that_fills_at_close_keeps_the_last_flush(small_disk, storage):
    if storage == 'mcap':
        make_mcap_reader()  # checked by a second reader: skipped first without it
    bag = small_disk / 'bag'
    writer = BagWriter(bag, storage)
    writer.add_topic('/depth', FLOAT64)
    for i in range(100):
        writer.write('/depth', 10 ** 9 + i, _serialized(i))
    writer.flush()
    for i in range(100, 20000):  # 800 KB, held in memory until the close writes them
        writer.write('/depth', 10 ** 9 + i, _serialized(i))
    with pytest.raises(BagWriteError, match='keeps the 100 message'):
        writer.close()
    assert [m.data for _, m in read_bag(bag)['/depth']] == list(range(100))
    if storage == 'mcap':
        assert len(_mcap_values(bag)) == 100


def _garbage_bag(tmp_path, kind):
    """Make a folder (or file) given to ``report`` and ``identify`` as a bag, but not one."""
    bag = tmp_path / 'bag'
    if kind == 'a file':
        bag.write_text('not a bag\n')
        return bag
    if kind == 'truncated':
        writer = BagWriter(bag, 'mcap')
        writer.add_topic('/depth', FLOAT64)
        for i in range(2000):
            writer.write('/depth', 10 ** 9 + i * 10 ** 7, _serialized(i))
        writer.close()
        data = next(bag.glob('*.mcap'))
        data.write_bytes(data.read_bytes()[:data.stat().st_size // 2])
        return bag
    bag.mkdir()
    levels = ['a0: &a0 [x, x, x, x, x, x, x, x, x]'] + [
        f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 9)]
    metadata = {'not yaml': b'rosbag2_bagfile_information: [1, 2\n',
                'binary': bytes(range(256)) * 4,
                'missing keys': b'rosbag2_bagfile_information: {version: 5}\n',
                'alias bomb': '\n'.join(levels).encode()}[kind]
    (bag / 'metadata.yaml').write_bytes(metadata)
    return bag


@pytest.mark.parametrize('tool', ['report', 'identify'])
@pytest.mark.parametrize('kind', ['a file', 'not yaml', 'binary', 'missing keys', 'alias bomb',
                                  'truncated'])
def test_report_and_identify_refuse_a_garbage_bag_in_one_line(tool, kind, tmp_path, capsys):
    import importlib
    main = importlib.import_module(f'tether_mpc.tools.{tool}').main
    bag = _garbage_bag(tmp_path, kind)
    assert main([str(bag), '--out', str(tmp_path / 'out')]) == 2
    error = capsys.readouterr().err
    assert error.startswith('error: ') and str(bag) in error
    assert error.count('\n') == 1 and len(error) < 400


def test_the_player_path_refuses_a_bag_whose_metadata_is_an_alias_bomb(tmp_path):
    from tether_mpc.io.bag import raw_messages
    bag = _garbage_bag(tmp_path, 'alias bomb')
    with pytest.raises(ValueError, match='alias'):
        next(raw_messages(bag))
