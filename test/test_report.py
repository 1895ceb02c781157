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

"""``report --day``: a day's holds, from the files the mission writes (no ROS)."""

from datetime import datetime
from datetime import timezone
import json

import matplotlib.pyplot as plt
import pytest

from tether_mpc.io.daily import append_hold
from tether_mpc.io.daily import read_holds
from tether_mpc.tools.report import day_figure
from tether_mpc.tools.report import main
from tether_mpc.tools.report import time_tick_labels

DAY_START = 1767225600.0  # 2026-01-01T00:00:00Z


def write_day(data):
    """Write a day of six casts' holds (one interrupted, three settled); return its folder."""
    for index in range(6):
        start = DAY_START + 900.0 * index
        settled = index % 2 == 1
        ended = 'settled' if settled else ('interrupted' if index == 4 else 'time')
        append_hold(data, {
            'event': 'hold', 'plan': index + 1, 'segment': 1, 'source': f'cast {index}',
            'target_depth': 2.0 + index, 'start': start, 'end': start + 120.0,
            'settled': start + 40.0 if settled else None, 'settle': settled, 'ended': ended,
            'samples': 0 if index == 2 else 100,
            'mean_depth': None if index == 2 else 2.01 + index,
            'std_depth': None if index == 2 else 0.02,
            'min_depth': None if index == 2 else 1.95 + index,
            'max_depth': None if index == 2 else 2.06 + index})
    return data / '2026-01-01'


@pytest.mark.parametrize('source', ['', 'holds.csv', 'holds.nc'])
def test_a_day_of_holds_is_summed_up_and_drawn(tmp_path, capsys, source):
    day = write_day(tmp_path / 'data')
    out = tmp_path / 'figures'
    assert main(['--day', str(day / source), '--out', str(out), '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary['holds'], summary['settle_holds'], summary['settled'],
            summary['interrupted']) == (6, 3, 3, 1)
    assert summary['first_start'] == '2026-01-01T00:00:00.000Z'
    assert summary['hold_time_s'] == 720.0 and summary['mean_settle_s'] == 40.0
    figure = (out / 'holds.png').read_bytes()
    assert figure.startswith(b'\x89PNG') and len(figure) > 20000


def test_the_figure_goes_to_the_day_folder_and_each_hold_is_listed(tmp_path, capsys):
    day = write_day(tmp_path)
    assert main(['--day', str(day)]) == 0
    printed = capsys.readouterr().out
    assert 'plan 2 segment 1: 120.0 s at 3.010 ± 0.020 m' in printed
    assert 'ended settled, settled after 40.0 s' in printed and 'ended interrupted' in printed
    assert (day / 'holds.png').is_file()


def test_a_folder_without_holds_exits_2(tmp_path, capsys):
    assert main(['--day', str(tmp_path)]) == 2
    assert 'no holds.csv or holds.nc' in capsys.readouterr().err
    (tmp_path / 'holds.csv').write_text('cut sh')
    assert main(['--day', str(tmp_path)]) == 2
    assert 'no holds in it' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['--day', str(tmp_path), 'out/run'])


def hold_at(start, length, plan):
    """Return a hold of ``length`` s from epoch ``start``, settled, its depth heard."""
    return {'event': 'hold', 'plan': plan, 'segment': 1, 'source': 'cast', 'target_depth': 2.0,
            'start': start, 'end': start + length, 'settled': start + 0.5 * length,
            'settle': True, 'ended': 'settled', 'samples': 10, 'mean_depth': 2.01,
            'std_depth': 0.02, 'min_depth': 1.97, 'max_depth': 2.05}


def time_labels(holds):
    figure = day_figure(holds)
    try:
        figure.canvas.draw()
        return [label.get_text() for label in figure.axes[0].get_xticklabels()]
    finally:
        plt.close(figure)


@pytest.mark.parametrize('starts, length, first', [
    ([7 * 3600.0 + 1440.0 + 10.0 * index for index in range(6)], 8.0, '07:24:'),  # a minute
    ([3600.0 * index for index in range(6)], 120.0, '00:00'),  # five hours
    ([7200.0 * index for index in range(12)], 3600.0, '00:00'),  # past midnight
])
def test_the_time_ticks_of_the_day_figure_are_all_told_apart(tmp_path, starts, length, first):
    for plan, start in enumerate(starts, 1):
        append_hold(tmp_path, hold_at(DAY_START + start, length, plan))
    labels = time_labels(read_holds(tmp_path / '2026-01-01'))
    assert len(labels) >= 3 and len(set(labels)) == len(labels), labels
    assert first in ' '.join(labels), labels


def test_time_tick_labels_are_as_short_as_telling_them_apart_lets_them_be():
    def ticks(*seconds):
        return [datetime.fromtimestamp(DAY_START + 7 * 3600.0 + value, timezone.utc)
                for value in seconds]

    assert time_tick_labels(ticks(0, 600, 1200)) == ['07:00', '07:10', '07:20']
    assert time_tick_labels(ticks(0, 10, 20)) == ['07:00:00', '07:00:10', '07:00:20']
    assert time_tick_labels(ticks(0.0, 0.1, 0.25)) == [
        '07:00:00.00', '07:00:00.10', '07:00:00.25']
    assert time_tick_labels(ticks(0, 86400)) == ['01-01 07:00', '01-02 07:00']
    assert time_tick_labels([]) == []
