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

"""Trusted time: the wall clock believed when it may be, steady time before, steps told."""

import datetime

import pytest
from tether_mpc.core.clock_trust import ClockSettings
from tether_mpc.core.clock_trust import KEPT_CHANGES
from tether_mpc.core.clock_trust import LOWER_BOUND
from tether_mpc.core.clock_trust import NONE
from tether_mpc.core.clock_trust import SAME_BOOT
from tether_mpc.core.clock_trust import SYSTEM
from tether_mpc.core.clock_trust import TRUSTED
from tether_mpc.core.clock_trust import TrustedTime
from tether_mpc.core.clock_trust import WALL
from tether_mpc.core.disk import day_folder
from tether_mpc.core.holds import dated_by_start
from tether_mpc.core.holds import hold_event
from tether_mpc.core.settings import SettingsError
from tether_mpc.io.daily import append_hold
from tether_mpc.io.daily import day_of
from tether_mpc.io.system_clock import boot_id
from tether_mpc.io.system_clock import clock_synchronised

NOW = 1797228000.0  # 2026-12-14T06:00:00Z
Y2000 = 946684800.0
YEAR = 365 * 86400.0


def test_clock_source_is_a_checked_setting():
    assert ClockSettings().clock_source == 'trusted'
    with pytest.raises(SettingsError, match='one of trusted, system'):
        ClockSettings(clock_source='gps')
    with pytest.raises(SettingsError, match='below the minimum'):
        ClockSettings(max_clock_jump=0.0)


def test_trusted_believes_the_wall_clock_and_tells_each_step_with_both_times():
    clock = TrustedTime('trusted', 60.0)
    assert clock.update(NOW, 100.0)[0]['event'] == 'clock_trusted'
    assert clock.now == NOW and clock.trusted and clock.basis == WALL
    assert clock.update(NOW + 30.0, 130.0) == []  # steady and wall agree: no event
    events = clock.update(NOW + 7200.0 + 40.0, 140.0)  # +2 h
    assert [e['event'] for e in events] == ['clock_step']
    assert events[0]['from'] == NOW + 40.0 and events[0]['to'] == NOW + 7240.0
    assert '+7200 s' in events[0]['text'] and '2026-12-14T06:00:40Z' in events[0]['text']
    assert clock.now == NOW + 7240.0  # trusted: the source
    events = clock.update(NOW + 3600.0 + 50.0, 150.0)  # then -1 h
    assert events[0]['event'] == 'clock_step' and '-3600 s' in events[0]['text']


def test_system_before_sync_plans_from_the_kept_time_a_lower_bound_after_a_reboot():
    kept = {'utc': NOW - 3600.0, 'steady': 5000.0, 'boot': 'boot-a'}
    # Another boot, the wall clock at 2000: at least the kept time plus the time since boot.
    clock = TrustedTime('system', 60.0, kept, boot='boot-b')
    assert clock.update(Y2000, 40.0, synchronised=False) == []
    assert clock.now == NOW - 3600.0 + 40.0 and not clock.trusted
    assert clock.basis == LOWER_BOUND
    # NTP: the real time is later; believed, and said with what was planned before.
    events = clock.update(NOW, 50.0, synchronised=True)
    assert {e['event'] for e in events} == {'clock_step', 'clock_trusted'}
    assert clock.now == NOW and clock.trusted
    # A lost sync later: steady time since the trusted time, not the wall clock.
    clock.update(Y2000, 60.0, synchronised=False)
    assert clock.now == NOW + 10.0 and clock.basis == SAME_BOOT
    assert clock.anchor(70.0) == {'utc': NOW + 20.0, 'steady': 70.0, 'boot': 'boot-b'}


def test_system_in_the_same_boot_is_exact_and_with_nothing_kept_there_is_no_time():
    kept = {'utc': NOW, 'steady': 5000.0, 'boot': 'boot-a'}
    clock = TrustedTime('system', 60.0, kept, boot='boot-a')
    clock.update(NOW + YEAR, 5100.0)
    assert clock.now == NOW + 100.0 and clock.trusted and clock.basis == SAME_BOOT
    nothing = TrustedTime('system', 60.0, None, boot='boot-a')
    nothing.update(NOW + YEAR, 10.0)
    assert nothing.now is None and not nothing.trusted and nothing.basis == NONE
    assert nothing.anchor(10.0) is None


def test_a_trusted_clock_behind_the_kept_time_says_the_kept_one_was_wrong():
    kept = {'utc': NOW + YEAR, 'steady': 10.0, 'boot': 'boot-a'}  # kept by a year-ahead clock
    clock = TrustedTime('trusted', 60.0, kept, boot='boot-b')
    events = clock.update(NOW, 20.0)
    assert [e['event'] for e in events] == ['clock_trusted', 'clock_behind_kept']
    assert 'that one was wrong' in events[1]['text'] and clock.now == NOW


def test_unsound_kept_anchors_are_ignored_and_the_system_is_asked(tmp_path):
    for kept in ({'utc': 'x', 'steady': 1.0}, {'utc': -5.0, 'steady': 1.0}, [], None):
        assert TrustedTime('system', 60.0, kept).kept is None
    marker = tmp_path / 'synchronized'
    marker.touch()
    assert clock_synchronised(str(marker)) is True
    assert clock_synchronised(str(tmp_path / 'none')) in (True, False)
    assert isinstance(boot_id(), str) and boot_id(str(tmp_path / 'none')) == ''


@pytest.mark.parametrize('step, hold_day, other_day', [
    (+600.0, '2026-03-01', '2026-03-02'),   # the hold starts 23:59:50; after the step: 00:10
    (-900.0, '2026-03-02', '2026-03-01'),   # it starts 00:04:50; after the step: 23:50
])
def test_a_hold_across_a_clock_step_at_midnight_is_in_the_day_of_its_bag(
        tmp_path, step, hold_day, other_day):
    # Under clock_source trusted the wall clock is believed, steps too; the recorder names the
    # bag by the trusted time when the cast starts, the planner dates the hold by the wall
    # clock when it publishes, after the step: the mission node dates it by its start.
    midnight = datetime.datetime(2026, 3, 2, tzinfo=datetime.timezone.utc).timestamp()
    start_utc = midnight - 10.0 if step > 0 else midnight + 290.0
    clock = TrustedTime(TRUSTED, 60.0)
    offset = start_utc - 1040.0  # UTC minus steady before the step; the hold starts at 1040 s
    events = [clock.update(steady + offset, steady) for steady in (1000.0, 1020.0, 1040.0, 1060.0)]
    assert [[e['event'] for e in got] for got in events] == [['clock_trusted'], [], [], []]
    bag_day = day_folder(clock.now - 30.0)  # the cast (and its bag) began 30 s before
    assert bag_day == hold_day
    events = clock.update(1070.0 + offset + step, 1070.0)  # the step, mid-hold
    assert [e['event'] for e in events] == ['clock_step']
    stepped = offset + step
    for steady in (1080.0, 1090.0):
        assert clock.update(steady + stepped, steady) == []
    record = {'event': 'hold', 'plan': 3, 'segment': 2, 'source': 'mission',
              'target_depth': 4.0, 'start': 1040.0, 'end': 1090.0, 'settled': 1050.0,
              'ended': 'time', 'settle': True, 'mean_depth': 4.01, 'std_depth': 0.01,
              'min_depth': 3.99, 'max_depth': 4.03, 'samples': 1000}
    published = hold_event(record, 1090.5, stepped)
    assert day_of(published['start']) == other_day  # as the planner dates it: the other day
    event = dated_by_start(published, stepped, clock.utc_at)
    assert event['start'] == pytest.approx(start_utc)
    assert event['end'] - event['start'] == pytest.approx(50.0)  # steady durations kept
    assert event['settled'] - event['start'] == pytest.approx(10.0)
    assert append_hold(tmp_path, event, station='b1') == tmp_path / hold_day / 'holds.csv'
    assert not (tmp_path / other_day).exists()
    # A hold wholly after the step is dated by the stepped clock; without a step, unmoved.
    later = hold_event({**record, 'start': 1100.0, 'end': 1110.0, 'settled': None},
                       1110.5, stepped)
    assert dated_by_start(later, stepped, clock.utc_at) is later
    assert clock.utc_at(1100.0) == pytest.approx(1100.0 + stepped)
    assert clock.utc_at(1060.0) == pytest.approx(1060.0 + offset)


def test_the_steps_kept_for_dating_are_bounded_and_a_lower_bound_then_trusted_is_one():
    clock = TrustedTime(SYSTEM, 60.0, kept={'utc': 1.7e9, 'steady': 10.0, 'boot': 'old'},
                        boot='new')
    clock.update(1.0e9 + 5.0, 5.0)  # before sync: the kept time plus the time since boot
    assert clock.basis == LOWER_BOUND and clock.changes == []
    clock.update(1.8e9, 6.0, synchronised=True)  # trusted: the time acted on steps
    assert len(clock.changes) == 1
    assert clock.utc_at(5.5) == pytest.approx(1.7e9 + 5.5)  # as it was planned then
    assert clock.utc_at(6.5) == pytest.approx(1.8e9 + 0.5)
    for n in range(KEPT_CHANGES + 5):
        clock.update(1.8e9 + 1000.0 * (n + 1), 7.0 + n, synchronised=True)
    assert len(clock.changes) == KEPT_CHANGES
    assert TrustedTime(SYSTEM, 60.0).utc_at(1.0) is None  # nothing to act on
