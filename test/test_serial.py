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

"""The serial link's recovery and the emulated boards, on pseudo-terminals."""

import os
import time

import pytest
from tether_mpc.core.ms5837 import compensate
from tether_mpc.core.protocol import checksum
from tether_mpc.core.protocol import numbers
from tether_mpc.core.settings import WinchLimits
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.serial_link import SerialLink
from tether_mpc.tools.emulator import Emulator
from tether_mpc.tools.emulator import PROM
from tether_mpc.tools.emulator import raw_for
from tether_mpc.tools.emulator import SensorBoard
from tether_mpc.tools.emulator import StepperBoard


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


def test_the_emulated_boards_ride_the_same_sea_as_sim_plant(tmp_path):
    # The emulator runs the core plant with sim_plant's settings: its swell included.
    emulator = Emulator(collect_parameters([], ['sim_plant.wave_height=0.5']),
                        tmp_path / 'stepper', tmp_path / 'sensor')
    try:
        heaves = set()
        for _ in range(20):
            emulator.step()
            heaves.add(round(emulator.plant.heave, 6))
        assert emulator.plant.sea is not None and len(heaves) > 10
    finally:
        emulator.close()
