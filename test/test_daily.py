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

"""The daily hold files: CSV rows that survive a kill, a CF NetCDF file rewritten whole."""

import os

import numpy as np
import pytest
from scipy.io import netcdf_file

from tether_mpc.io import daily
from tether_mpc.io.daily import append_hold
from tether_mpc.io.daily import COLUMNS
from tether_mpc.io.daily import FILL
from tether_mpc.io.daily import read_csv
from tether_mpc.io.daily import read_holds

DAY_START = 1767225600.0  # 2026-01-01T00:00:00Z


def hold(index, **changes):
    """Return a "hold" event as parse_hold_event gives it, ``index`` hours into the day."""
    start = DAY_START + 3600.0 * index + 0.125
    event = {'event': 'hold', 'plan': index + 1, 'segment': 2, 'source': 'mission m, cast 1',
             'target_depth': 2.0 + index, 'start': start, 'end': start + 30.0,
             'settled': start + 12.5, 'settle': True, 'ended': 'settled', 'samples': 600,
             'mean_depth': 2.0 + index + 0.004, 'std_depth': 0.006,
             'min_depth': 1.98 + index, 'max_depth': 2.02 + index, 'time': 1234.5}
    event.update(changes)
    return event


def without_time(event):
    return {k: v for k, v in event.items() if k != 'time'}


NO_DEPTH = {'samples': 0, 'mean_depth': None, 'std_depth': None, 'min_depth': None,
            'max_depth': None}


def test_holds_go_to_their_days_csv_and_netcdf_and_read_back_the_same(tmp_path):
    events = [hold(0), hold(1, settled=None, settle=False, ended='time', **NO_DEPTH),
              hold(2, ended='interrupted', settled=None, source='depth, "quoted"\nnext')]
    paths = [append_hold(tmp_path / 'data', event) for event in events]
    folder = tmp_path / 'data' / '2026-01-01'
    assert paths == [folder / 'holds.csv'] * 3
    lines = paths[0].read_text().splitlines()
    assert lines[0] == ','.join(COLUMNS) and len(lines) == 4
    assert lines[1].startswith('2026-01-01T00:00:00.125Z,2026-01-01T00:00:30.125Z,'
                               '2026-01-01T00:00:12.625Z,1767225600.125,')
    expected = [without_time(e) for e in events]
    expected[2]['source'] = 'depth, "quoted" next'  # one row, one line
    assert read_holds(folder) == expected
    assert read_holds(folder / 'holds.csv') == expected
    assert read_holds(folder / 'holds.nc') == expected
    assert sorted(p.name for p in folder.iterdir()) == ['holds.csv', 'holds.nc']  # no temp
    # The next UTC day has a folder of its own.
    append_hold(tmp_path / 'data', hold(24))
    assert [h['plan'] for h in read_holds(tmp_path / 'data' / '2026-01-02')] == [25]


def test_the_netcdf_file_follows_cf(tmp_path):
    append_hold(tmp_path, hold(0))
    append_hold(tmp_path, hold(1, settled=None, settle=False, ended='time', **NO_DEPTH))
    with netcdf_file(tmp_path / '2026-01-01' / 'holds.nc', 'r', mmap=False) as dataset:
        assert dataset.version_byte == 1  # NetCDF-3 classic
        assert dataset.Conventions == b'CF-1.8' and dataset.featureType == b'timeSeries'
        assert b'2026-01-01' in dataset.title and b'holds.csv (2 holds)' in dataset.history
        assert dataset.dimensions['obs'] == 2
        variables = dataset.variables
        time = variables['time']
        assert (time.units, time.standard_name, time.calendar, time.axis) == (
            b'seconds since 1970-01-01 00:00:00', b'time', b'standard', b'T')
        assert time[:].tolist() == [DAY_START + 15.125, DAY_START + 3615.125]
        assert variables['time_bnds'][:].tolist() == [
            [DAY_START + 0.125, DAY_START + 30.125], [DAY_START + 3600.125, DAY_START + 3630.125]]
        depth = variables['depth']
        assert (depth.units, depth.standard_name, depth.positive, depth.axis) == (
            b'm', b'depth', b'down', b'Z')
        assert depth[:].tolist() == [2.004, FILL] and depth._FillValue == FILL
        assert variables['depth_std'].cell_methods == b'time: standard_deviation'
        assert variables['settled_time'][:].tolist() == [DAY_START + 12.625, FILL]
        for name in ('depth_min', 'depth_max', 'hold_start', 'hold_end', 'target_depth',
                     'samples', 'plan', 'segment'):
            assert variables[name][:].shape == (2,), name
        assert variables['samples'][:].tolist() == [600, 0]
        assert variables['ended'].flag_meanings == b'time settled interrupted'
        assert variables['station'].cf_role == b'timeseries_id'


def test_each_fill_value_has_the_type_of_its_variable(tmp_path):
    # CF and the NetCDF user guide; scipy stores a bare float as a 32-bit float.
    append_hold(tmp_path, hold(1, settled=None, settle=False, ended='time', **NO_DEPTH))
    with netcdf_file(tmp_path / '2026-01-01' / 'holds.nc', 'r', mmap=False) as dataset:
        filled = {name: variable for name, variable in dataset.variables.items()
                  if hasattr(variable, '_FillValue')}
        assert sorted(filled) == ['depth', 'depth_max', 'depth_min', 'depth_std',
                                  'settled_time']
        for name, variable in filled.items():
            fill = np.asarray(variable._FillValue)
            # Byte order aside (the file is big-endian, an attribute read back native).
            assert fill.dtype == variable.data.dtype.newbyteorder('='), name
            assert fill.dtype == np.float64 and fill == FILL, name
            assert variable[:].tolist() == [FILL], name


def station_of(folder):
    with netcdf_file(folder / 'holds.nc', 'r', mmap=False) as dataset:
        return dataset.variables['station'][:].tobytes().decode('utf-8')


def test_the_station_is_the_buoy_given_else_the_data_folder(tmp_path):
    append_hold(tmp_path / 'b7' / 'data', hold(0), station='buoy7')
    append_hold(tmp_path / 'b8' / 'data', hold(0), station='')  # empty: as if not given
    append_hold(tmp_path / 'b9' / 'data', hold(0))
    assert [station_of(tmp_path / buoy / 'data' / '2026-01-01')
            for buoy in ('b7', 'b8', 'b9')] == ['buoy7', 'data', 'data']
    # Each append names the station anew: the file says who wrote it last.
    append_hold(tmp_path / 'b9' / 'data', hold(1), station='buoy9')
    assert station_of(tmp_path / 'b9' / 'data' / '2026-01-01') == 'buoy9'
    with pytest.raises(ValueError, match='station must be text'):
        append_hold(tmp_path / 'b10', hold(0), station=7)
    assert not (tmp_path / 'b10').exists()


def test_a_row_cut_short_by_a_kill_is_skipped_and_the_next_starts_on_a_fresh_line(tmp_path):
    path = append_hold(tmp_path, hold(0))
    whole = path.read_bytes()
    append_hold(tmp_path, hold(1))
    cut = path.read_bytes()[:len(whole) + 60]  # killed half way through the second row
    path.write_bytes(cut)
    assert [h['plan'] for h in read_holds(path)] == [1]
    assert read_csv(path)[1] == 1  # one line skipped
    append_hold(tmp_path, hold(2))
    assert path.read_bytes().startswith(cut + b'\n')
    assert [h['plan'] for h in read_holds(path)] == [1, 3]
    assert [h['plan'] for h in read_holds(path.parent / 'holds.nc')] == [1, 3]
    # Cut at a cell boundary or with a digit changed: the CRC-32 gives it away.
    lines = path.read_text().splitlines()
    lines[-1] = lines[-1].replace(',2.004,', ',2.005,').replace(',4.004,', ',4.005,')
    path.write_text('\n'.join(lines) + '\n')
    assert [h['plan'] for h in read_holds(path)] == [1]
    # Cut inside the header of a new file: the rows after it still read.
    other = tmp_path / 'other' / '2026-01-01'
    other.mkdir(parents=True)
    (other / 'holds.csv').write_text('start_utc,end_')
    append_hold(tmp_path / 'other', hold(3))
    assert [h['plan'] for h in read_holds(other)] == [4]


@pytest.mark.parametrize('changes, reason', [
    ({'event': 'settled', 'end': None, 'ended': None}, 'only "hold" events'),
    ({'ended': 'late'}, 'ended must be one of'),
    ({'samples': 0}, 'exactly when there are samples'),
    ({'start': float('nan')}, 'start must be finite'),
])
def test_a_malformed_event_writes_nothing(tmp_path, changes, reason):
    with pytest.raises(ValueError, match=reason):
        append_hold(tmp_path, hold(0, **changes))
    assert list(tmp_path.iterdir()) == []


def test_a_failed_netcdf_rewrite_leaves_the_old_file_whole(tmp_path, monkeypatch):
    append_hold(tmp_path, hold(0))
    netcdf = tmp_path / '2026-01-01' / 'holds.nc'
    before = netcdf.read_bytes()

    def no_room(source, target):
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(daily.os, 'replace', no_room)
    with pytest.raises(OSError):
        append_hold(tmp_path, hold(1))
    assert netcdf.read_bytes() == before
    assert sorted(os.listdir(netcdf.parent)) == ['holds.csv', 'holds.nc']
    monkeypatch.undo()
    assert [h['plan'] for h in read_holds(netcdf)] == [1]
    assert [h['plan'] for h in read_holds(netcdf.parent / 'holds.csv')] == [1, 2]
    append_hold(tmp_path, hold(2))  # the next append brings the NetCDF up to date
    assert [h['plan'] for h in read_holds(netcdf)] == [1, 2, 3]
    assert sorted(os.listdir(netcdf.parent)) == ['holds.csv', 'holds.nc']  # no temp left


def test_what_is_not_a_day_of_holds_is_refused(tmp_path):
    with pytest.raises(ValueError, match='no holds.csv or holds.nc'):
        read_holds(tmp_path)
    (tmp_path / 'holds.nc').write_bytes(b'CDF\x01' + bytes(np.arange(40, dtype='u1')))
    with pytest.raises(ValueError, match='not'):
        read_holds(tmp_path / 'holds.nc')
    (tmp_path / 'holds.csv').write_text('just,some\ntext\n')
    assert read_holds(tmp_path) == []


def test_a_netcdf_that_cannot_be_written_loses_no_row_and_says_so(tmp_path, monkeypatch):
    from tether_mpc.io.daily import NetcdfNotUpdated
    real = daily.write_netcdf

    def full(*args, **kwargs):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(daily, 'write_netcdf', full)
    with pytest.raises(NetcdfNotUpdated) as caught:
        append_hold(tmp_path, hold(0))
    assert caught.value.errno == 28 and caught.value.csv.name == 'holds.csv'
    assert len(read_csv(caught.value.csv)[0]) == 1  # the row is kept
    # Space again: the next hold rewrites the NetCDF whole, the first hold with it.
    monkeypatch.setattr(daily, 'write_netcdf', real)
    path = append_hold(tmp_path, hold(1))
    assert len(read_holds(path.with_name('holds.nc'))) == 2
