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

"""The recorder's disk rules: bag names, day folders, the size bound, the free-space floor."""

import calendar

import pytest
from tether_mpc.core.disk import bag_key
from tether_mpc.core.disk import bags_to_delete
from tether_mpc.core.disk import cast_bag_name
from tether_mpc.core.disk import CastSplitter
from tether_mpc.core.disk import CLOSE
from tether_mpc.core.disk import day_folder
from tether_mpc.core.disk import FreeSpaceGate
from tether_mpc.core.disk import MB
from tether_mpc.core.disk import RESUME
from tether_mpc.core.disk import START
from tether_mpc.core.disk import STOP

# 2026-03-01 23:59:58 UTC: two seconds before the UTC day changes.
LATE = calendar.timegm((2026, 3, 1, 23, 59, 58))


def test_day_folders_and_names_go_by_utc_not_local_time(monkeypatch):
    monkeypatch.setenv('TZ', 'Pacific/Kiritimati')  # UTC+14: the local day is already the 2nd
    assert day_folder(LATE) == '2026-03-01'
    assert day_folder(LATE + 2.0) == '2026-03-02'
    assert cast_bag_name(LATE, 7) == '235958-plan7'
    assert cast_bag_name(LATE + 2.5, 8) == '000000-plan8'


def test_a_name_taken_in_the_same_second_gets_a_suffix():
    assert cast_bag_name(LATE, 3, {'235958-plan3'}) == '235958-plan3-2'
    assert cast_bag_name(LATE, 3, {'235958-plan3', '235958-plan3-2'}) == '235958-plan3-3'
    with pytest.raises(ValueError, match='plan'):
        cast_bag_name(LATE, -1)
    with pytest.raises(ValueError, match='plan'):
        cast_bag_name(LATE, True)


def test_only_the_recorders_own_folders_have_a_key_and_keys_sort_oldest_first():
    assert bag_key('2026-03-01', 'notes') is None
    assert bag_key('2026-03-01', '235958-plan3.old') is None
    assert bag_key('March', '235958-plan3') is None
    names = [('2026-03-02', '000001-plan1'), ('2026-03-01', '235958-plan3-2'),
             ('2026-03-01', '235958-plan3'), ('2026-02-28', '120000-plan12'),
             ('2026-03-01', '090000-plan2')]
    ordered = sorted(names, key=lambda n: bag_key(*n))
    assert ordered == [('2026-02-28', '120000-plan12'), ('2026-03-01', '090000-plan2'),
                       ('2026-03-01', '235958-plan3'), ('2026-03-01', '235958-plan3-2'),
                       ('2026-03-02', '000001-plan1')]


def test_the_size_bound_deletes_the_oldest_first_until_within_it():
    bags = [(3, 30), (1, 10), (2, 20), (4, 40)]  # (age order, bytes), out of order
    assert bags_to_delete(bags, 100) == []  # 100 is within 100
    assert bags_to_delete(bags, 99) == [1]
    assert bags_to_delete(bags, 70) == [1, 2]
    assert bags_to_delete(bags, 69) == [1, 2, 3]
    assert bags_to_delete(bags, 0) == []  # no bound
    assert bags_to_delete([], 10) == []


def test_the_size_bound_never_deletes_the_bag_being_written():
    bags = [(1, 10), (2, 20), (3, 30), (4, 40)]
    assert bags_to_delete(bags, 60, current=1) == [2, 3]  # 10 + 40 left
    # The current bag alone over the bound: every other bag goes, the current stays.
    assert bags_to_delete(bags, 5, current=4) == [1, 2, 3]
    assert bags_to_delete([(9, 500)], 5, current=9) == []


def test_the_free_space_floor_stops_and_resumes_only_past_the_margin():
    gate = FreeSpaceGate(100 * MB, 50 * MB)
    free = iter([500, 101, 99, 120, 149.9, 150, 149, 99, 99])
    seen = [gate.update(next(free) * MB) for _ in range(9)]
    assert seen == [None, None, STOP, None, None, RESUME, None, STOP, None]
    assert not gate.open and gate.resume_at == 150 * MB


def test_no_floor_never_stops_and_bad_floors_are_refused():
    gate = FreeSpaceGate(0, 0)
    assert [gate.update(f) for f in (10, 0, 0)] == [None, None, None] and gate.open
    with pytest.raises(ValueError):
        FreeSpaceGate(-1, 0)


def _state(name, plan, source='cast_plan x', time=0.0):
    state = {'state': name, 'plan': plan, 'source': source, 'segment': 1, 'segments': 2,
             'time': time}
    if name == 'waiting':
        state.update(plan=0, segment=0, segments=0, source='')
    return state


def test_a_new_plan_starts_a_bag_and_a_paused_or_holding_one_does_not():
    split = CastSplitter(tail=5.0)
    assert split.update(_state('waiting', 0), 0.0) is None
    assert split.update(_state('moving', 1), 1.0) == START
    split.opened()
    assert split.plan == 1
    for name in ('moving', 'holding', 'paused', 'holding'):
        assert split.update(_state(name, 1), 2.0) is None
    assert split.update(_state('moving', 2, 'depth_command 3 m'), 3.0) == START


def test_a_resumed_plan_stays_in_the_bag_of_its_cast():
    split = CastSplitter(tail=5.0)
    assert split.update(_state('moving', 4), 0.0) == START
    split.opened()
    assert split.update(_state('paused', 4), 1.0) is None
    assert split.update(_state('moving', 5, 'cast_plan x (resumed)'), 2.0) is None
    assert split.plan == 5 and split.recording
    # Not recording (the floor closed the bag): the rest of the cast is not a new cast either.
    split.closed()
    assert split.update(_state('moving', 6, 'cast_plan x (resumed) (resumed)'), 3.0) is None
    assert split.update(_state('moving', 7, 'restart recovery: up'), 4.0) == START


def test_a_recorder_started_mid_cast_records_the_rest_but_not_a_cast_ended_a_tail_ago():
    assert CastSplitter(5.0).update(_state('holding', 3), 0.0) == START
    assert CastSplitter(5.0).update(_state('moving', 3, 'x (resumed)'), 0.0) == START
    assert CastSplitter(5.0).update(dict(_state('done', 3), plan_end=10.0), 15.0) is None
    # Ended 1 s before the recorder heard of it (discovery): the 4 s left of its tail.
    split = CastSplitter(5.0)
    assert split.update(dict(_state('done', 3), plan_end=10.0), 11.0) == START
    split.opened()
    assert split.tick(14.9) is None and split.tick(15.0) == CLOSE


def test_an_ended_cast_closes_its_bag_after_the_tail():
    split = CastSplitter(tail=5.0)
    assert split.update(_state('moving', 1), 0.0) == START
    split.opened()
    assert split.tick(100.0) is None  # still running
    assert split.update(_state('done', 1), 10.0) is None
    assert split.update(_state('done', 1), 12.0) is None  # first seen done at 10 s
    assert split.tick(14.9) is None
    assert split.tick(15.0) == CLOSE
    split.closed()
    assert split.tick(20.0) is None  # closed: nothing more to close


def test_a_planner_that_started_again_starts_a_new_bag_even_under_the_same_number():
    split = CastSplitter(tail=5.0)
    assert split.update(_state('holding', 1), 0.0) == START
    split.opened()
    assert split.update(_state('waiting', 0), 1.0) is None
    assert split.update(_state('moving', 1), 2.0) == START


def test_a_negative_tail_is_refused():
    with pytest.raises(ValueError):
        CastSplitter(-1.0)


def test_numbered_bags_sort_by_their_sequence_whatever_their_dates_say():
    assert cast_bag_name(LATE, 7, sequence=12) == '235958-plan7-n000012'
    assert cast_bag_name(LATE, 7, sequence=13, trusted=False) == '235958-plan7-n000013-untrusted'
    with pytest.raises(ValueError, match='sequence'):
        cast_bag_name(LATE, 7, sequence=0)
    names = [('2026-12-14', '060000-plan9-n000004'),  # the clock right again
             ('2000-01-01', '000130-plan3-n000003-untrusted'),  # booted at 2000
             ('2027-12-14', '060000-plan2-n000002'),  # a year ahead
             ('2026-12-13', '120000-plan1'),  # the older naming: before every numbered bag
             ('2026-12-14', '050000-plan1-n000001')]
    ordered = [name for _, name in sorted(names, key=lambda n: bag_key(*n))]
    assert ordered == ['120000-plan1', '050000-plan1-n000001', '060000-plan2-n000002',
                       '000130-plan3-n000003-untrusted', '060000-plan9-n000004']


def test_misdated_bags_under_max_total_size_no_newer_bag_goes_before_an_older_one():
    # Bags made in turn while the clock said 2000, then a year ahead, then the right time.
    days = ['2000-01-01', '2000-01-01', '2027-12-14', '2027-12-14', '2026-12-14', '2026-12-14']
    bags = [(bag_key(day, f'120000-plan{i}-n{i:06d}'), 10) for i, day in enumerate(days, 1)]
    for bound in range(0, 61, 10):
        doomed = bags_to_delete(bags, bound if bound else -1, current=bags[-1][0])
        # Always the oldest made, in the order made: never a newer one while an older is kept.
        assert doomed == [key for key, _ in bags[:len(doomed)]]
    assert bags_to_delete(bags, 30, current=bags[-1][0]) == [bags[0][0], bags[1][0],
                                                             bags[2][0]]
