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

"""One bag per cast on disk: listed oldest first, the oldest deleted to keep the bound."""

import calendar
import datetime
import os

from tether_mpc.io.bag_folders import cast_bags
from tether_mpc.io.bag_folders import enforce_total_size
from tether_mpc.io.bag_folders import new_bag_path
from tether_mpc.nodes.recorder import bag_output
from tether_mpc.nodes.recorder import default_bag_root

NOON = calendar.timegm((2026, 3, 1, 12, 0, 0))


def _bag(root, day, name, size):
    folder = root / day / name
    folder.mkdir(parents=True)
    (folder / 'data.mcap').write_bytes(b'x' * size)
    (folder / 'metadata.yaml').write_text('')
    return folder


def test_bags_are_listed_oldest_first_and_only_the_recorders_own(tmp_path):
    newest = _bag(tmp_path, '2026-03-02', '010000-plan1', 100)
    oldest = _bag(tmp_path, '2026-02-27', '230000-plan9', 300)
    middle = _bag(tmp_path, '2026-03-01', '120000-plan4', 200)
    (tmp_path / '2026-03-01' / 'notes').mkdir()  # a person's folder: not a bag of ours
    (tmp_path / 'holds.csv').write_text('')
    found = cast_bags(tmp_path)
    assert [path for _, path, _ in found] == [oldest, middle, newest]
    assert [size for _, _, size in found] == [300, 200, 100]
    assert cast_bags(tmp_path / 'missing') == []


def test_the_oldest_bags_go_first_never_the_current_and_empty_days_go_too(tmp_path):
    oldest = _bag(tmp_path, '2026-02-27', '230000-plan9', 300)
    middle = _bag(tmp_path, '2026-03-01', '120000-plan4', 200)
    current = _bag(tmp_path, '2026-03-02', '010000-plan1', 1000)
    (tmp_path / '2026-03-01' / 'notes').mkdir()
    deleted, total, failed = enforce_total_size(tmp_path, 1100, current)
    assert [p for p, _ in deleted] == [oldest, middle] and failed == []
    assert total == 1000 and current.exists()
    assert not (tmp_path / '2026-02-27').exists()  # left empty: removed
    assert (tmp_path / '2026-03-01' / 'notes').exists()  # not ours: kept, and its day too
    assert enforce_total_size(tmp_path, 0, None) == ([], 1000, [])  # no bound
    # Without a current bag (between casts) the newest goes too when it alone is over.
    deleted, total, _ = enforce_total_size(tmp_path, 500, None)
    assert [p for p, _ in deleted] == [current] and total == 0


def test_within_the_bound_nothing_is_deleted(tmp_path):
    bags = [_bag(tmp_path, '2026-03-01', f'12000{i}-plan{i}', 100) for i in range(3)]
    assert enforce_total_size(tmp_path, 300, bags[-1]) == ([], 300, [])
    assert all(bag.exists() for bag in bags)


def test_a_new_bag_goes_into_the_day_folder_of_its_utc_date_under_a_free_name(tmp_path):
    assert new_bag_path(tmp_path, NOON, 2) == tmp_path / '2026-03-01' / '120000-plan2'
    _bag(tmp_path, '2026-03-01', '120000-plan2', 1)
    assert new_bag_path(tmp_path, NOON, 2) == tmp_path / '2026-03-01' / '120000-plan2-2'


def test_the_sequence_never_goes_back_and_misdated_bags_go_in_the_order_made(tmp_path):
    from tether_mpc.io.bag_folders import last_sequence
    from tether_mpc.io.bag_folders import take_sequence
    assert last_sequence(tmp_path) == 0 and take_sequence(tmp_path) == 1
    y2000 = calendar.timegm((2000, 1, 1, 0, 1, 30))
    made = []
    # One cast recorded while the clock said 2000, then four once it was right: each closed
    # bag is followed by the bound, as the recorder does.
    for seconds, trusted in [(y2000, False)] + [(NOON + 600.0 * k, True) for k in range(4)]:
        path = new_bag_path(tmp_path, seconds, len(made) + 1, take_sequence(tmp_path), trusted)
        made.append(_bag(tmp_path, path.parent.name, path.name, 100))
        enforce_total_size(tmp_path, 300, made[-1])
    assert made[0].name == '000130-plan1-n000002-untrusted'
    kept = [path for _, path, _ in cast_bags(tmp_path)]
    assert kept == made[-3:]  # the three newest, not the one named 2000 kept past them
    # Every bag deleted: the sequence goes on from its file, never back to 1.
    enforce_total_size(tmp_path, 1, None)
    assert cast_bags(tmp_path) == [] and take_sequence(tmp_path) == 7


def test_the_recorder_s_default_output_is_absolute_under_ros_home_wherever_it_starts(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv('ROS_HOME', str(tmp_path / 'ros_home'))
    now = datetime.datetime(2026, 5, 1, 12, 30, 5)
    assert default_bag_root() == str(tmp_path / 'ros_home' / 'tether_mpc' / 'bags')
    assert bag_output('', split=True) == default_bag_root()
    stamped = os.path.join(default_bag_root(), '20260501-123005')
    assert bag_output('', split=False, now=now) == stamped
    # ROS_HOME unset: ~/.ros, as ROS's own logs.
    monkeypatch.delenv('ROS_HOME')
    monkeypatch.setenv('HOME', str(tmp_path / 'home'))
    assert bag_output('', split=True) == str(tmp_path / 'home' / '.ros' / 'tether_mpc' / 'bags')
    # A given output is kept, a relative one made absolute against where the recorder starts.
    assert bag_output('/data/bags', split=True) == '/data/bags'
    assert bag_output('run/bag', split=False) == str(tmp_path / 'run' / 'bag')
    assert all(os.path.isabs(bag_output(out, split)) for out in ('', 'x', '/y')
               for split in (False, True))
