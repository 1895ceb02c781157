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

"""The shore tool's log: per buoy and UTC day, each sequence number once, gaps listed."""

import json

from tether_mpc.tools import shore
from tether_mpc.tools.shore import LogWriter
from tether_mpc.tools.shore import main
from tether_mpc.tools.shore import read_log

DAY = 86400.0
T0 = 1.8e9 - 1.8e9 % DAY  # a UTC midnight


def message(seq, t):
    return json.dumps({'seq': seq, 't': t, 'depth': 1.0}).encode()


def test_each_message_is_written_once_to_its_buoys_file_of_its_utc_day(tmp_path):
    writer = LogWriter(tmp_path)
    for seq, t in ((1, T0 - 1.0), (2, T0 + 1.0), (2, T0 + 1.0), (3, T0 + 2.0)):
        writer.take('tether/b1/telemetry', message(seq, t))
    writer.take('tether/b2/event', message(1, T0))
    writer.take('tether/b2/status', b'{"state": "online"}')  # not sequenced: not logged
    writer.take('tether/b2/telemetry', b'{"seq": "x"}')
    writer.take('elsewhere/b2/telemetry', message(9, T0))
    writer.close()
    assert sorted(p.name for p in (tmp_path / 'b1').iterdir()) == [
        '2027-01-14.jsonl', '2027-01-15.jsonl']
    assert writer.counts == {'written': 4, 'duplicates': 1, 'malformed': 2}
    logged = read_log(tmp_path)
    assert [m['seq'] for m in logged['b1']] == [1, 2, 3]
    assert logged['b2'][0]['kind'] == 'event'


def test_a_restarted_log_writes_no_duplicate_and_gaps_are_listed(tmp_path, capsys):
    first = LogWriter(tmp_path)
    for seq in (1, 2, 5):
        first.take('tether/b1/telemetry', message(seq, T0 + seq))
    first.close()
    again = LogWriter(tmp_path)
    again.take('tether/b1/telemetry', message(2, T0 + 2))
    again.take('tether/b1/telemetry', message(6, T0 + 6))
    again.close()
    assert again.counts['duplicates'] == 1
    assert main(['gaps', str(tmp_path)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report == {'buoy': 'b1', 'first': 1, 'last': 6, 'count': 4, 'missing': [[3, 4]]}


def test_a_large_fleet_keeps_only_so_many_files_open(tmp_path, monkeypatch):
    monkeypatch.setattr(shore, 'MAX_OPEN_FILES', 4)
    writer = LogWriter(tmp_path)
    for buoy in range(10):
        writer.take(f'tether/b{buoy}/telemetry', message(1, T0))
        assert len(writer._files) <= 4
    writer.take('tether/b0/telemetry', message(2, T0))  # its file opened again, appended
    writer.close()
    assert [m['seq'] for m in read_log(tmp_path)['b0']] == [1, 2]
    assert len(read_log(tmp_path)) == 10
