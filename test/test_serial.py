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

"""The serial protocol, the link's recovery, and the emulated boards, on pseudo-terminals."""

import os
import time

import pytest
from tether_mpc.core.board_check import MISMATCH_TIME
from tether_mpc.core.board_check import parse_state
from tether_mpc.core.board_check import RateCrossCheck
from tether_mpc.core.board_check import REPORT_WINDOW
from tether_mpc.core.ms5837 import compensate
from tether_mpc.core.protocol import checksum
from tether_mpc.core.protocol import decode
from tether_mpc.core.protocol import encode
from tether_mpc.core.protocol import LineSplitter
from tether_mpc.core.protocol import MAX_LINE
from tether_mpc.core.protocol import MAX_SEQ
from tether_mpc.core.protocol import Message
from tether_mpc.core.protocol import numbers
from tether_mpc.core.protocol import ProtocolError
from tether_mpc.core.settings import WinchLimits
from tether_mpc.emulator import PROM
from tether_mpc.emulator import raw_for
from tether_mpc.emulator import SensorBoard
from tether_mpc.emulator import StepperBoard
from tether_mpc.serial_link import SerialLink


def test_lines_round_trip_with_sequence_and_checksum():
    line = encode(7, 'RATE', -512.5)
    assert line == b'TM1,7,RATE,-512.5*' + line[-3:-1] + b'\n'
    message = decode(line)
    assert (message.seq, message.verb, numbers(message, 1)) == (7, 'RATE', [-512.5])


@pytest.mark.parametrize('line, reason', [
    (b'TM1,7,RATE,500*00', 'bad checksum'),
    (b'TM1,7,RATE,5', 'no checksum'),                       # truncated
    (b'TM1,7,RA\xffTE,500*11', 'not ASCII'),                 # garbled
    (b'TM1,7,RATE,500*G1', 'garbled checksum'),
    (b'TM2,7,RATE,500*%02X' % checksum('TM2,7,RATE,500'), 'version'),
    (b'TM1,x,RATE*%02X' % checksum('TM1,x,RATE'), 'malformed'),
    (b'A' * (MAX_LINE + 1), 'too long'),
    (b'TM1,28,RATE,600*3a', 'garbled checksum'),             # lower case: the spec forbids it
    (b'TM1,1,PING*+9', 'garbled checksum'),                 # int(, 16) would take it
    (b'TM1,999999999999,PING*%02X' % checksum('TM1,999999999999,PING'), 'out of range'),
    (b'TM1,65536,PING*%02X' % checksum('TM1,65536,PING'), 'out of range'),
    (b'TM1,000001,PING*%02X' % checksum('TM1,000001,PING'), 'out of range'),  # 6 digits
])
def test_bad_lines_are_refused_with_the_reason(line, reason):
    with pytest.raises(ProtocolError, match=reason):
        decode(line)


def test_the_refused_checksum_is_right_but_lower_case_and_the_last_sequence_is_taken():
    assert b'%02X' % checksum('TM1,28,RATE,600') == b'3A'  # so only its case is wrong
    assert decode(b'TM1,28,RATE,600*3A').verb == 'RATE'
    assert decode(encode(MAX_SEQ, 'PING')).seq == MAX_SEQ
    assert decode(encode(MAX_SEQ + 1, 'PING')).seq == 0  # a sender wraps


def test_a_field_that_does_not_parse_is_refused():
    with pytest.raises(ProtocolError, match='do not parse'):
        numbers(decode(encode(1, 'RATE', 'fast')), 1)
    with pytest.raises(ProtocolError, match='needs 1 field'):
        numbers(decode(encode(1, 'RATE')), 1)


def test_the_splitter_keeps_partial_lines_and_drops_endless_ones():
    splitter = LineSplitter()
    assert splitter.feed(b'TM1,1,PI') == []
    assert splitter.feed(b'NG*00\nTM1') == [b'TM1,1,PING*00']
    splitter.feed(b'x' * (3 * MAX_LINE))
    assert splitter.dropped == 1


def test_raw_readings_invert_the_datasheet_compensation():
    d1, d2 = raw_for(180000.0)
    assert compensate(d1, d2, PROM) == pytest.approx((180000.0, 20.0), abs=10.0)


def _serve(board, link, seconds):
    """Poll both ends for a while; return the link's messages and faults."""
    messages, faults = [], []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        board.poll()
        if hasattr(board, 'advance'):
            board.advance(0.005)  # the board's own clock: STATE reports, its watchdog
        got, bad = link.poll()
        messages += got
        faults += bad
        time.sleep(0.005)
    return messages, faults


@pytest.fixture
def stepper(tmp_path):
    board = StepperBoard(tmp_path / 'stepper', WinchLimits())
    connects = []
    link = SerialLink(str(tmp_path / 'stepper'), silence_timeout=0.5,
                      on_connect=lambda port: (connects.append(1), port.send('STOP')))
    yield board, link, connects
    link.close()
    board.vanish()


def test_the_link_stops_the_motor_on_connect_and_the_board_reports_state(stepper):
    board, link, connects = stepper
    board.rate = 800.0  # left running by a previous host
    messages, faults = _serve(board, link, 0.2)
    assert connects == [1] and board.rate == 0.0 and faults == []
    link.send('RATE', 600.0)
    messages, _ = _serve(board, link, 0.1)
    assert board.rate == 600.0
    assert messages[-1].verb == 'STATE' and float(messages[-1].fields[0]) == 600.0


def test_a_port_that_vanishes_mid_run_is_reopened_and_the_motor_stopped_again(stepper):
    board, link, connects = stepper
    _serve(board, link, 0.1)
    link.send('RATE', 900.0)
    _serve(board, link, 0.1)
    board.vanish()
    _, faults = _serve(board, link, 0.5)
    assert any(kind == 'port' for kind, _ in faults) and not link.connected
    assert not link.send('RATE', 900.0)  # nothing goes out while it is gone
    board.connect()
    board.rate = 900.0  # the board kept turning: the reconnection must stop it
    _serve(board, link, 1.0)
    assert link.connected and connects == [1, 1] and board.rate == 0.0


def test_a_silent_board_is_reported_and_a_bad_line_from_it_too(stepper):
    board, link, _ = stepper
    _serve(board, link, 0.1)
    board.silent = True
    _, faults = _serve(board, link, 0.8)
    assert any(kind == 'silent' for kind, _ in faults)
    board.silent = False
    _serve(board, link, 1.0)  # reopened
    os.write(board.master, b'TM2,1,STATE,0,0,OK*%02X\n' % checksum('TM2,1,STATE,0,0,OK'))
    _, faults = _serve(board, link, 0.2)
    assert any(kind == 'line' and 'version' in text for kind, text in faults)


def test_the_board_stops_the_motor_itself_when_the_host_goes_quiet(stepper):
    board, link, _ = stepper
    _serve(board, link, 0.1)
    link.send('RATE', 700.0)
    _serve(board, link, 0.1)
    assert board.advance(0.05) == 700.0
    time.sleep(0.6)
    assert board.advance(0.05) == 0.0 and board.flag == 'WDOG'


def test_the_board_answers_a_bad_line_with_an_error(stepper):
    board, link, _ = stepper
    _serve(board, link, 0.1)
    link.port.write(b'TM1,3,RATE,100*00\n')
    link.send('JUMP')
    messages, _ = _serve(board, link, 0.2)
    errors = [m.fields[0] for m in messages if m.verb == 'ERR']
    assert any('bad checksum' in e for e in errors) and any('unknown command' in e
                                                            for e in errors)


def test_the_sensor_board_streams_pressure_or_raw_readings(tmp_path):
    board = SensorBoard(tmp_path / 'sensor')
    link = SerialLink(str(tmp_path / 'sensor'))
    try:
        _serve(board, link, 0.1)
        board.emit(150000.0)
        messages, _ = _serve(board, link, 0.1)
        assert messages[-1].verb == 'PT' and numbers(messages[-1], 2) == [150000.0, 20.0]
        link.send('MODE', 'RAW')
        link.send('PROM?')
        messages, _ = _serve(board, link, 0.1)
        board.emit(150000.0)
        messages += _serve(board, link, 0.1)[0]
        prom = next(m for m in messages if m.verb == 'PROM')
        raw = next(m for m in messages if m.verb == 'RAW')
        pressure, _ = compensate(*numbers(raw, 2, int), numbers(prom, 7, int))
        assert pressure == pytest.approx(150000.0, abs=10.0)
    finally:
        link.close()
        board.vanish()


def test_the_board_refuses_a_lower_case_checksum_like_the_nodes(stepper):
    board, link, _ = stepper
    _serve(board, link, 0.1)
    link.port.write(b'TM1,28,RATE,600*3a\n')
    messages, _ = _serve(board, link, 0.2)
    assert board.rate == 0.0 and board.bad_lines == 1
    assert any(m.verb == 'ERR' and 'garbled checksum' in m.fields[0] for m in messages)


def _state(*fields):
    return Message(1, 'STATE', tuple(str(f) for f in fields))


def test_a_state_report_is_parsed_or_refused():
    assert parse_state(_state('-512.5', '-1200', 'WDOG')) == (-512.5, -1200, 'WDOG')
    for fields, reason in [(('1', '2'), 'needs 3'), (('nan', '0', 'OK'), 'not a finite'),
                           (('1', '2.5', 'OK'), 'do not parse'), (('1', '2', 'ok'), 'flag')]:
        with pytest.raises(ProtocolError, match=reason):
            parse_state(_state(*fields))


def _follow(check, board, commands, period=0.05):
    """Command each rate for one period; the board reports board(time, rate); return faults."""
    faults = []
    for step, rate in enumerate(commands):
        now = step * period
        check.commanded(now, rate)
        fault = check.reported(now + 0.01, board(now, rate))
        if fault is not None:
            faults.append((now, fault))
    return faults


def test_a_board_that_follows_its_commands_late_and_ramping_is_never_a_fault():
    ramp = [min(6000.0 * 0.05 * k, 1500.0) for k in range(40)] + [0.0] * 20  # then a stop
    history = []

    def late(now, rate):  # two periods late, ramping down at 6000 Hz/s after the stop
        history.append(rate)
        old = history[max(len(history) - 3, 0)]
        return max(old, history[-2] - 6000.0 * 0.05) if len(history) > 1 else 0.0
    assert _follow(RateCrossCheck(mismatch_time=0.1), late, ramp) == []
    history.clear()  # the window is what allows for it: without one, the same board is a fault
    assert _follow(RateCrossCheck(window=0.01, mismatch_time=0.1), late, ramp)


def test_a_board_that_applies_another_rate_is_a_fault_once_it_lasts():
    def clamped(now, rate):  # a board whose own limit is 300 Hz
        return min(rate, 300.0)
    faults = _follow(RateCrossCheck(), clamped, [600.0] * 30)
    assert faults, 'a board at half the commanded rate must be a fault'
    first, text = faults[0]
    assert MISMATCH_TIME <= first + 0.01 < MISMATCH_TIME + 0.1
    assert 'reports 300 Hz but was commanded 600 .. 600 Hz' in text
    # One odd report among good ones is not a fault; nor are rates within the tolerance.
    check = RateCrossCheck()
    assert _follow(check, lambda now, rate: 0.0 if now == 0.5 else rate * 1.01,
                   [600.0] * 30) == []
    check.reset()
    assert check.commanded_range(0.0) is None and check.reported(0.0, 900.0) is None
    check.commanded(0.0, 100.0)
    check.commanded(0.1, 200.0)
    assert check.commanded_range(0.1 + REPORT_WINDOW) == (200.0, 200.0)
