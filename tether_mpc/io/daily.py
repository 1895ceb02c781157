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
The data people keep: one row per hold, in a folder per day, as CSV and as CF NetCDF.

:func:`append_hold` takes a "hold" event (as :func:`tether_mpc.core.holds.parse_hold_event`
gives it: times UTC, s since the Unix epoch; depths m, positive down) and

- appends one row to ``<data_dir>/<YYYY-MM-DD>/holds.csv`` (the UTC day of the hold's start;
  a header on a new file), in one write, ``fsync``-ed: a process killed while writing leaves
  at most a partial last line. Each row ends with the CRC-32 of the rest of it, so a cut or
  damaged row is skipped by :func:`read_holds`, and the next append starts on a fresh line;
- rewrites ``<same folder>/holds.nc`` from the whole CSV: NetCDF-3 classic (CF-1.8), written
  to a temporary file, ``fsync``-ed and renamed over the old one, so it is always whole.

The CSV's columns are :data:`COLUMNS`: the hold's start, end and settled time in ISO 8601 UTC
(``..._utc``) and as epoch seconds, how it ended (``time``, ``settled``, ``interrupted``),
whether it was a hold "until settled" (``settle``, true/false), the plan and segment numbers,
the plan's source, the target depth, the number of depth readings and their mean, standard
deviation, minimum and maximum (m; empty with no readings, as is a settled time that is none).

The NetCDF file has one dimension ``obs`` (a hold each). ``time`` is the middle of the hold
(``time_bnds`` its start and end, CF cell bounds), ``depth`` the mean depth over it (the Z
coordinate, ``positive`` down), ``depth_std``, ``depth_min``, ``depth_max`` (cell methods
standard deviation, minimum, maximum over the hold), ``hold_start``, ``hold_end``,
``settled_time`` (``_FillValue`` where none), ``target_depth``, ``samples``, ``plan``,
``segment``, ``ended`` and ``settle`` (flags), ``source`` (text). ``featureType`` is
``timeSeries``: one buoy, a fixed station (``station``, its ``timeseries_id``: the name
:func:`append_hold` is given, the mission node's namespace, else the data folder's name),
observed hold after hold; the depth each hold was at is the observation's vertical
coordinate. A ``_FillValue`` has the type of its variable (CF, the NetCDF user guide).
"""

import csv
from datetime import datetime
from datetime import timezone
import io
import math
import os
from pathlib import Path
import zlib

import numpy as np

from ..core.holds import check_hold_event
from ..core.holds import ENDINGS
from ..core.holds import HOLD

CSV_NAME = 'holds.csv'
NETCDF_NAME = 'holds.nc'
COLUMNS = ('start_utc', 'end_utc', 'settled_utc', 'start', 'end', 'settled', 'ended', 'settle',
           'plan', 'segment', 'source', 'target_depth', 'samples', 'mean_depth', 'std_depth',
           'min_depth', 'max_depth', 'crc32')
# A real file holds tens of rows a day; the bound keeps a damaged one from filling memory.
MAX_CSV_BYTES = 64 * 1024 * 1024
FILL = 9.969209968386869e36  # the NetCDF default fill value of a double
# Attributes that CF and the NetCDF user guide want in the type of their variable.
_TYPED_ATTRIBUTES = ('_FillValue', 'missing_value', 'valid_min', 'valid_max', 'valid_range')
EPOCH_UNITS = 'seconds since 1970-01-01 00:00:00'
_OPTIONAL = ('settled', 'mean_depth', 'std_depth', 'min_depth', 'max_depth')


def utc_text(seconds):
    """Return ISO 8601 UTC text (milliseconds, ``Z``) of epoch ``seconds``; '' for None."""
    if seconds is None:
        return ''
    moment = datetime.fromtimestamp(seconds, timezone.utc)
    return moment.isoformat(timespec='milliseconds').replace('+00:00', 'Z')


def day_of(seconds):
    """Return ``YYYY-MM-DD``, the UTC day of epoch ``seconds``."""
    return datetime.fromtimestamp(seconds, timezone.utc).strftime('%Y-%m-%d')


def _number_text(value):
    return '' if value is None else repr(float(value))


def _row_text(event):
    """Return the CSV line of a checked hold event, its CRC-32 last, ending in a newline."""
    source = ' '.join(event['source'].splitlines())  # one row, one line
    cells = [utc_text(event['start']), utc_text(event['end']), utc_text(event['settled']),
             _number_text(event['start']), _number_text(event['end']),
             _number_text(event['settled']), event['ended'],
             'true' if event['settle'] else 'false', str(event['plan']), str(event['segment']),
             source, _number_text(event['target_depth']), str(event['samples'])]
    cells += [_number_text(event[name]) for name in ('mean_depth', 'std_depth', 'min_depth',
                                                     'max_depth')]
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator='').writerow(cells)
    body = buffer.getvalue()
    return f'{body},{zlib.crc32(body.encode("utf-8")):08x}\n'


def _header_text():
    return ','.join(COLUMNS) + '\n'


def _fsync_folder(folder):
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _write_all(descriptor, data):
    while data:
        data = data[os.write(descriptor, data):]


class NetcdfNotUpdated(OSError):
    """
    The hold's CSV row was written but the day's NetCDF could not be rewritten.

    Nothing is lost: the row is in ``csv`` (the attribute), and the NetCDF is rewritten whole,
    this row with it, at the day's next hold. ``error`` is the NetCDF's ``OSError``.
    """

    def __init__(self, csv, error):
        super().__init__(error.errno, error.strerror or str(error))
        self.csv = csv
        self.error = error


def append_hold(data_dir, event, station=None):
    """
    Keep one hold: a row of the day's ``holds.csv``, and the day's ``holds.nc`` rewritten.

    Parameters
    ----------
    data_dir : str or pathlib.Path
        The folder of the day folders.
    event : dict
        A "hold" event as :func:`tether_mpc.core.holds.parse_hold_event` returns it (its
        ``time`` may be left out).
    station : str, optional
        The buoy's name, the NetCDF file's ``station`` (its ``timeseries_id``; UTF-8, at
        most 64 bytes kept). The mission node gives the last part of its namespace. None
        or empty: the name of ``data_dir`` (which, with the layout ``DIR/data/<day>``, is
        ``data`` for every buoy).

    Returns
    -------
    pathlib.Path
        The CSV file the row went to.

    Raises
    ------
    ValueError
        If ``event`` is not a well-formed "hold" event, or ``station`` not text (nothing is
        written).
    NetcdfNotUpdated
        If the row was written to the CSV but the NetCDF could not be rewritten (an OSError:
        the row is kept, and goes into the NetCDF with the next hold of the day).
    OSError
        If the CSV row cannot be written (the hold is not kept).

    """
    if not isinstance(event, dict):
        raise ValueError('hold event must be a dict')
    if station is not None and not isinstance(station, str):
        raise ValueError(f'station must be text, not {type(station).__name__}')
    checked = check_hold_event(dict(event, time=event.get('time', 0.0)))
    if checked['event'] != HOLD:
        raise ValueError(f'only "hold" events are kept, not {checked["event"]!r}')
    folder = Path(data_dir) / day_of(checked['start'])
    made = not folder.is_dir()
    folder.mkdir(parents=True, exist_ok=True)
    if made:
        _fsync_folder(folder.parent)
    path = folder / CSV_NAME
    created = not path.exists()
    descriptor = os.open(path, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        size = os.fstat(descriptor).st_size
        if size == 0:
            prefix = _header_text()
        elif os.pread(descriptor, 1, size - 1) != b'\n':
            prefix = '\n'  # a row cut short by a kill: this one starts on a line of its own
        else:
            prefix = ''
        _write_all(descriptor, (prefix + _row_text(checked)).encode('utf-8'))
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
    if created:
        _fsync_folder(folder)
    try:
        rows, _ = read_csv(path)
        write_netcdf(folder / NETCDF_NAME, rows,
                     station=station or Path(data_dir).resolve().name)
    except OSError as error:
        raise NetcdfNotUpdated(path, error) from None
    return path


def _optional_float(text):
    return None if text == '' else float(text)


def _parse_row(cells):
    """Return the hold of one CSV row (a list of cells), or raise ValueError."""
    if len(cells) != len(COLUMNS):
        raise ValueError(f'{len(cells)} cells, not {len(COLUMNS)}')
    values = dict(zip(COLUMNS, cells))
    if values['settle'] not in ('true', 'false'):
        raise ValueError('settle must be true or false')
    event = {'event': HOLD, 'plan': int(values['plan']), 'segment': int(values['segment']),
             'source': values['source'], 'target_depth': float(values['target_depth']),
             'start': float(values['start']), 'end': float(values['end']),
             'settle': values['settle'] == 'true', 'ended': values['ended'],
             'samples': int(values['samples']), 'time': 0.0}
    for name in _OPTIONAL:
        event[name] = _optional_float(values[name])
    hold = check_hold_event(event)
    del hold['time']
    return hold


def read_csv(path):
    """
    Read a day's ``holds.csv``.

    Returns
    -------
    tuple
        ``(holds, skipped)``: the holds (dicts, the fields of a "hold" event but ``time``),
        in file order, and how many lines were skipped (cut short, damaged, not rows).

    """
    path = Path(path)
    if path.stat().st_size > MAX_CSV_BYTES:
        raise ValueError(f'{path}: larger than {MAX_CSV_BYTES} bytes: not a day of holds')
    holds, skipped = [], 0
    with open(path, 'rb') as stream:
        lines = stream.read().split(b'\n')
    if lines and lines[-1] == b'':
        lines.pop()
    for number, raw in enumerate(lines):
        if number == 0 and raw.decode('utf-8', 'replace') + '\n' == _header_text():
            continue
        try:
            line = raw.decode('utf-8')
            body, _, crc = line.rpartition(',')
            if not body or crc != f'{zlib.crc32(body.encode("utf-8")):08x}':
                raise ValueError('its CRC-32 does not match')
            holds.append(_parse_row(next(csv.reader([line]))))
        except (ValueError, UnicodeDecodeError, csv.Error, StopIteration):
            skipped += 1
    return holds, skipped


def _char_array(texts, width):
    array = np.zeros((len(texts), width), 'S1')
    for index, text in enumerate(texts):
        data = text.encode('utf-8')[:width]
        array[index, :len(data)] = np.frombuffer(data, 'S1')
    return array


def _type_attributes(dataset):
    """
    Put each variable's fill value (and valid range) in the variable's own type.

    scipy stores a bare Python float as a 32-bit float (NC_FLOAT), whatever the variable:
    a double's ``_FillValue`` would be a float, which CF and the NetCDF user guide forbid.
    """
    for variable in dataset.variables.values():
        for key in _TYPED_ATTRIBUTES:
            if hasattr(variable, key):
                setattr(variable, key, np.array(getattr(variable, key), variable.data.dtype))


def _filled(values):
    return np.array([FILL if value is None else value for value in values], 'f8')


def write_netcdf(path, holds, station='tether_mpc'):
    """
    Write ``holds`` (dicts as :func:`read_csv` gives) to a CF-1.8 NetCDF-3 file, atomically.

    The file is written beside ``path`` under a temporary name, ``fsync``-ed and renamed over
    ``path`` (then the folder ``fsync``-ed): a reader sees the old file or the new one.
    """
    from scipy.io import netcdf_file
    if not holds:
        raise ValueError('no holds to write')
    path = Path(path)
    temporary = path.parent / f'.{path.name}.{os.getpid()}.tmp'
    sources = [hold['source'] for hold in holds]
    width = max([1] + [len(text.encode('utf-8')) for text in sources])
    try:
        _write_dataset(netcdf_file, temporary, holds, station, width, sources)
        with open(temporary, 'rb+') as stream:
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)  # the old file stays as it was
        raise
    _fsync_folder(path.parent)


def _write_dataset(netcdf_file, temporary, holds, station, width, sources):
    day = day_of(holds[0]['start'])
    written = datetime.now(timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ')
    dataset = netcdf_file(temporary, 'w', version=1)
    try:
        dataset.Conventions = 'CF-1.8'
        dataset.title = f'tether_mpc holds of {day} (UTC): depth of the payload at each hold'
        dataset.featureType = 'timeSeries'
        dataset.source = 'tether_mpc trajectory_publisher hold_event'
        dataset.history = (f'{written} tether_mpc.io.daily: rewritten from {CSV_NAME} '
                           f'({len(holds)} holds)')
        dataset.comment = ('One observation per hold. time: the middle of the hold, time_bnds '
                           'its start and end; depth: the mean measured depth over it.')
        dataset.createDimension('obs', len(holds))
        dataset.createDimension('nv', 2)
        dataset.createDimension('source_strlen', width)
        name = station.encode('utf-8')[:64] or b'tether_mpc'
        dataset.createDimension('station_strlen', len(name))
        variable = dataset.createVariable('station', 'c', ('station_strlen',))
        variable.cf_role = 'timeseries_id'
        variable.long_name = "buoy (its name, or the data folder's)"
        variable[:] = np.frombuffer(name, 'S1')

        def double(var_name, values, **attributes):
            variable = dataset.createVariable(var_name, 'd', ('obs',))
            for key, value in attributes.items():
                setattr(variable, key, value)
            variable[:] = values
            return variable

        starts = np.array([hold['start'] for hold in holds], 'f8')
        ends = np.array([hold['end'] for hold in holds], 'f8')
        double('time', 0.5 * (starts + ends), standard_name='time',
               long_name='middle of the hold', units=EPOCH_UNITS, calendar='standard', axis='T',
               bounds='time_bnds')
        bounds = dataset.createVariable('time_bnds', 'd', ('obs', 'nv'))
        bounds[:] = np.column_stack([starts, ends])
        stats = {'depth': ('mean_depth', 'mean', 'mean depth of the payload over the hold'),
                 'depth_std': ('std_depth', 'standard_deviation',
                               'standard deviation of the depth over the hold'),
                 'depth_min': ('min_depth', 'minimum', 'least depth over the hold'),
                 'depth_max': ('max_depth', 'maximum', 'greatest depth over the hold')}
        for var_name, (field, method, long_name) in stats.items():
            extra = {'positive': 'down', 'axis': 'Z'} if var_name == 'depth' else {
                'coordinates': 'time depth'}
            double(var_name, _filled([hold[field] for hold in holds]), standard_name='depth',
                   long_name=long_name, units='m', cell_methods=f'time: {method}',
                   _FillValue=FILL, **extra)
        double('hold_start', starts, long_name='start of the hold', units=EPOCH_UNITS,
               calendar='standard')
        double('hold_end', ends, long_name='end of the hold', units=EPOCH_UNITS,
               calendar='standard')
        double('settled_time', _filled([hold['settled'] for hold in holds]),
               long_name='when the depth settled (hold until settled)', units=EPOCH_UNITS,
               calendar='standard', _FillValue=FILL)
        double('target_depth', [hold['target_depth'] for hold in holds], long_name='depth the '
               'hold was planned at', units='m', positive='down', coordinates='time depth')
        for var_name, long_name in (('samples', 'depth readings in the hold'),
                                    ('plan', "the planner's plan number"),
                                    ('segment', 'segment of the plan, from 1')):
            variable = dataset.createVariable(var_name, 'i', ('obs',))
            variable.long_name = long_name
            variable.units = '1'
            variable[:] = np.array([hold[var_name] for hold in holds], 'i4')
        variable = dataset.createVariable('ended', 'b', ('obs',))
        variable.long_name = 'how the hold ended'
        variable.flag_values = np.arange(len(ENDINGS), dtype='i1')
        variable.flag_meanings = ' '.join(ENDINGS)
        variable[:] = np.array([ENDINGS.index(hold['ended']) for hold in holds], 'i1')
        variable = dataset.createVariable('settle', 'b', ('obs',))
        variable.long_name = 'whether the hold was one until settled'
        variable.flag_values = np.array([0, 1], 'i1')
        variable.flag_meanings = 'fixed_time until_settled'
        variable[:] = np.array([1 if hold['settle'] else 0 for hold in holds], 'i1')
        variable = dataset.createVariable('source', 'c', ('obs', 'source_strlen'))
        variable.long_name = 'what started the plan'
        variable[:] = _char_array(sources, width)
        _type_attributes(dataset)
    finally:
        dataset.close()


def _text(chars):
    return b''.join(chars.tolist()).rstrip(b'\0').decode('utf-8', 'replace')


def read_netcdf(path):
    """Read a day's ``holds.nc`` into holds (dicts as :func:`read_csv` gives)."""
    from scipy.io import netcdf_file
    dataset = netcdf_file(path, 'r', mmap=False)
    try:
        names = ('hold_start', 'hold_end', 'settled_time', 'depth', 'depth_std', 'depth_min',
                 'depth_max', 'target_depth', 'samples', 'plan', 'segment', 'ended', 'settle')
        missing = [name for name in names + ('source',) if name not in dataset.variables]
        if missing:
            raise ValueError(f'no {", ".join(missing)}')
        data = {name: np.array(dataset.variables[name][:]) for name in names}
        sources = np.array(dataset.variables['source'][:])
    finally:
        dataset.close()

    def value(name, index):
        number = float(data[name][index])
        return None if number == FILL or not math.isfinite(number) else number

    holds = []
    for index in range(data['hold_start'].shape[0]):
        ended = int(data['ended'][index])
        hold = {'event': HOLD, 'plan': int(data['plan'][index]),
                'segment': int(data['segment'][index]), 'source': _text(sources[index]),
                'target_depth': float(data['target_depth'][index]),
                'start': float(data['hold_start'][index]), 'end': float(data['hold_end'][index]),
                'settled': value('settled_time', index),
                'settle': bool(data['settle'][index]),
                'ended': ENDINGS[ended] if 0 <= ended < len(ENDINGS) else str(ended),
                'samples': int(data['samples'][index]),
                'mean_depth': value('depth', index), 'std_depth': value('depth_std', index),
                'min_depth': value('depth_min', index), 'max_depth': value('depth_max', index),
                'time': 0.0}
        hold = check_hold_event(hold)
        del hold['time']
        holds.append(hold)
    return holds


def read_holds(path):
    """
    Read a day's holds from its folder, its ``holds.csv`` or its ``holds.nc``.

    A folder is read from its CSV (the NetCDF where there is no CSV). Lines of a CSV that
    are cut short or damaged are skipped.

    Returns
    -------
    list of dict
        One per hold, in the order written: the fields of a "hold" event but ``time``.

    Raises
    ------
    ValueError
        If ``path`` holds no day of holds.
    OSError
        If it cannot be read.

    """
    path = Path(path)
    if path.is_dir():
        if (path / CSV_NAME).is_file():
            path = path / CSV_NAME
        elif (path / NETCDF_NAME).is_file():
            path = path / NETCDF_NAME
        else:
            raise ValueError(f'{path}: no {CSV_NAME} or {NETCDF_NAME} here')
    if path.suffix == '.nc':
        try:
            return read_netcdf(path)
        except OSError:
            raise
        except Exception as error:  # a damaged file fails in scipy's reader in many ways
            raise ValueError(f'{path}: not a readable NetCDF file of holds '
                             f'({type(error).__name__}: {str(error)[:120]})') from None
    return read_csv(path)[0]
