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

"""The shore protocol: commands checked (schema, size, age, sequence, envelope), telemetry."""

import json

import numpy as np
import pytest
from tether_mpc.core.holds import HoldStatistics
from tether_mpc.core.holds import parse_hold_event
from tether_mpc.core.node_settings import MqttSettings
from tether_mpc.core.node_settings import ShoreLinkSettings
from tether_mpc.core.settings import DepthEnvelope
from tether_mpc.core.settings import SettingsError
from tether_mpc.core.shore_protocol import check_envelope
from tether_mpc.core.shore_protocol import check_fresh
from tether_mpc.core.shore_protocol import command_payload
from tether_mpc.core.shore_protocol import CommandRefused
from tether_mpc.core.shore_protocol import encode
from tether_mpc.core.shore_protocol import hold_event
from tether_mpc.core.shore_protocol import hold_scores
from tether_mpc.core.shore_protocol import missing
from tether_mpc.core.shore_protocol import parse_command
from tether_mpc.core.shore_protocol import parse_topic
from tether_mpc.core.shore_protocol import reply
from tether_mpc.core.shore_protocol import SequenceBook
from tether_mpc.core.shore_protocol import telemetry
from tether_mpc.core.shore_protocol import topic

NOW = 1.8e9
CAP = ShoreLinkSettings().command_max_bytes
PLAN = {'start_depth': 0.0, 'segments': [{'depth': 2.0, 'move_time': 10.0, 'hold_time': 5.0},
                                         {'depth': 0.0, 'move_time': 10.0}]}


def command(**fields):
    base = {'sender': 'operator', 'seq': 7, 'time': NOW, 'command': 'depth', 'depth': 3.0}
    base.update(fields)
    return json.dumps({k: v for k, v in base.items() if v is not None}).encode()


def refusal(payload, cap=CAP):
    with pytest.raises(CommandRefused) as caught:
        parse_command(payload, cap)
    return caught.value


def test_a_well_formed_command_of_each_kind_is_read():
    depth = parse_command(command(), CAP)
    assert depth == {'sender': 'operator', 'seq': 7, 'time': NOW, 'command': 'depth',
                     'depth': 3.0}
    cast = parse_command(command_payload('op', 8, NOW, 'cast', plan=PLAN), CAP)
    assert cast['plan'] == PLAN
    for name in ('stop', 'release', 'tare'):
        assert parse_command(command_payload('op', 9, NOW, name), CAP)['command'] == name


@pytest.mark.parametrize('payload, reason', [
    (b'{not json', 'not JSON'),
    (b'\xff\xfe', 'not JSON'),
    (b'[1, 2]', 'JSON object'),
    (b'{"sender": "op", "seq": 1, "time": NaN, "command": "tare"}', 'not JSON'),
    (command(seq='7'), 'seq'),
    (command(seq=True), 'seq'),
    (command(seq=0), 'seq'),
    (command(seq=2 ** 60), 'seq'),
    (command(sender='op/+'), 'sender name'),
    (command(sender=None), 'sender name'),
    (command(command='explode'), 'not one of'),
    (command(depth='3'), 'expected a number'),
    (command(depth=None), 'missing depth'),
    (command(time=None), 'missing time'),
    (b'{"sender": "op", "seq": 1, "time": 1e400, "command": "tare"}', 'finite'),
    (command(extra=1), 'unknown key'),
    (command_payload('op', 1, NOW, 'cast', plan=[1, 2]), 'cast plan object'),
    (b'[' * 5000 + b']' * 5000, 'not JSON'),
])
def test_malformed_commands_are_refused_with_a_reason(payload, reason):
    assert reason in str(refusal(payload))


def test_a_refusal_names_the_command_when_its_sender_and_seq_could_be_read():
    refused = refusal(command(depth='deep'))
    assert (refused.sender, refused.seq, refused.command) == ('operator', 7, 'depth')
    unreadable = refusal(b'{oops')
    assert (unreadable.sender, unreadable.seq) == (None, None)


def test_a_huge_command_is_refused_by_its_size_before_it_is_read():
    huge = command_payload('op', 1, NOW, 'cast', plan={'segments': [{'depth': 1.0}] * 5000})
    assert len(huge) > CAP
    assert f'more than the {CAP} accepted' in str(refusal(huge))


def test_freshness_refuses_old_and_future_commands_and_takes_those_in_the_window():
    fresh = parse_command(command(time=NOW - 29.0), CAP)
    check_fresh(fresh, NOW, 30.0)
    for sent, word in ((NOW - 31.0, 'old'), (NOW + 31.0, 'future')):
        with pytest.raises(CommandRefused, match=f'stale.*{word}'):
            check_fresh(parse_command(command(time=sent), CAP), NOW, 30.0)


def test_a_replayed_or_reordered_seq_is_refused_and_senders_are_apart():
    book = SequenceBook({'operator': 5})
    taken = parse_command(command(seq=6), CAP)
    book.check(taken)
    book.take(taken)
    with pytest.raises(CommandRefused, match='replayed'):
        book.check(taken)
    with pytest.raises(CommandRefused, match='reordered'):
        book.check(parse_command(command(seq=4), CAP))
    book.check(parse_command(command(sender='other', seq=1), CAP))  # its own sequence
    assert SequenceBook(book.last).last == {'operator': 6}


def test_the_envelope_is_the_planners_depth_range_and_plan_rules():
    envelope = DepthEnvelope(max_depth=10.0)
    assert check_envelope(parse_command(command(depth=10.0), CAP), envelope) is None
    for depth, reason in ((10.5, 'past the maximum depth'), (-0.5, 'above the surface')):
        with pytest.raises(CommandRefused, match=reason):
            check_envelope(parse_command(command(depth=depth), CAP), envelope)
    cast = parse_command(command_payload('op', 1, NOW, 'cast', plan=PLAN), CAP)
    assert check_envelope(cast, envelope) == PLAN
    deep = dict(PLAN, segments=[{'depth': 12.0}])
    with pytest.raises(CommandRefused, match='past the maximum depth'):
        check_envelope(parse_command(command_payload('op', 2, NOW, 'cast', plan=deep), CAP),
                       envelope)
    idle = {'segments': [{'depth': 0.0}]}
    with pytest.raises(CommandRefused, match='takes no time'):
        check_envelope(parse_command(command_payload('op', 3, NOW, 'cast', plan=idle), CAP),
                       envelope)
    odd = {'segments': [{'depth': 1.0, 'speed': 3}]}
    with pytest.raises(CommandRefused, match='unknown key'):
        check_envelope(parse_command(command_payload('op', 4, NOW, 'cast', plan=odd), CAP),
                       envelope)


def test_topics_are_per_buoy_and_refuse_wildcards():
    assert topic('buoy3', 'telemetry') == 'tether/buoy3/telemetry'
    assert parse_topic('tether/buoy3/cmd') == ('buoy3', 'cmd')
    for bad in ('tether/+/cmd', 'tether/b/other', 'other/b/cmd', 'tether/a/b/cmd'):
        with pytest.raises(ValueError):
            parse_topic(bad)
    with pytest.raises(ValueError):
        topic('#', 'cmd')


def test_telemetry_is_compact_and_carries_the_sequence_number():
    cast = {'state': 'holding', 'plan': 2, 'segment': 1, 'segments': 3}
    message = telemetry(123456, NOW + 0.12345, 3.51234, 3.5, cast,
                        {'state': 'ok', 'latched': False},
                        {'state': 'running', 'command_hz': 12.345}, dropped=0)
    assert message['seq'] == 123456 and message['t'] == round(NOW + 0.12345, 3)
    assert (message['depth'], message['seg'], message['hz']) == (3.512, '1/3', 12.3)
    # Cellular data costs money: the summary stays about 170 bytes.
    assert len(encode(message)) < 200
    empty = telemetry(1, NOW)
    assert empty['depth'] is None and empty['cast'] is None and empty['mission'] is None
    with_mission = telemetry(123456, NOW, 3.51234, 3.5, cast, {'state': 'ok', 'latched': False},
                             {'state': 'running', 'command_hz': 12.345},
                             mission={'state': 'running', 'name': 'x' * 100})
    assert with_mission['mission'] == 'running' and len(encode(with_mission)) < 200


def test_a_reply_names_the_command_it_answers():
    answer = reply(9, NOW, refusal(command(depth='x')), False, 'bad')
    assert (answer['sender'], answer['cmd_seq'], answer['accepted']) == ('operator', 7, False)


def test_a_hold_is_scored_from_the_planners_figures_of_the_depths_measured_during_it():
    depths = np.array([2.1, 1.9, 2.0, 2.05])
    statistics = HoldStatistics()
    for depth in depths:
        statistics.add(depth)
    hold = {'event': 'hold', 'plan': 1, 'segment': 2, 'source': 'cast_plan',
            'target_depth': 2.0, 'start': 10.0, 'end': 13.0, 'settled': 12.0, 'settle': True,
            'ended': 'settled', 'time': 5.0, **statistics.summary()}
    scores = hold_scores(parse_hold_event(json.dumps(hold)))
    errors = depths - 2.0
    assert scores['n'] == 4 and scores['s'] == 3.0 and scores['settled'] == 2.0
    assert scores['mse'] == pytest.approx(np.mean(errors ** 2))
    assert scores['mean'] == pytest.approx(np.mean(errors))
    assert scores['max_abs'] == pytest.approx(0.1) and scores['ended'] == 'settled'
    ended = hold_event('hold_ended', 3, NOW, hold, scores)
    assert (ended['plan'], ended['seg'], ended['target']) == (1, 2, 2.0)
    none = hold_scores(dict(hold, samples=0, mean_depth=None, std_depth=None, min_depth=None,
                            max_depth=None, settled=None))
    assert none['mse'] is None and none['n'] == 0 and none['settled'] is None


def test_gaps_are_found_from_the_sequence_numbers():
    assert missing([1, 2, 3, 6, 7, 9, 9]) == [(4, 5), (8, 8)]
    assert missing([]) == []


def test_the_link_settings_refuse_what_cannot_work():
    with pytest.raises(SettingsError, match='reconnect_min'):
        MqttSettings(reconnect_min=10.0, reconnect_max=5.0)
    with pytest.raises(SettingsError, match='buoy_id'):
        MqttSettings(buoy_id='a/b')
    with pytest.raises(SettingsError):
        ShoreLinkSettings(telemetry_period=0.0)
