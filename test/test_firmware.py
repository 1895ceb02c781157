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
The real firmware binary (Mega 2560 ELF) under simavr, at its pins and serial ports.

No ROS: the test is the host, writing TM1 lines to the firmware's UARTs (pseudo-terminals)
and reading the STEP/DIR/ENA edges and the lines the harness saw arrive, in the simulated
CPU's time (16 MHz cycles).
"""

import os
from pathlib import Path
import shutil
import time

import pytest
import serial
from tether_mpc.core.ms5837 import check_prom
from tether_mpc.core.ms5837 import compensate
from tether_mpc.core.protocol import decode
from tether_mpc.core.protocol import encode
from tether_mpc.core.protocol import LineSplitter
from tether_mpc.core.protocol import numbers
from tether_mpc.core.protocol import ProtocolError
from tether_mpc.core.protocol import Sequence
from tether_mpc.io.serial_link import SerialLink
from tether_mpc.tools.emulator import PROM
from tether_mpc.tools.emulator import raw_for
from tether_mpc.tools.firmware import build
from tether_mpc.tools.firmware import FirmwareError
from tether_mpc.tools.firmware import Harness

MAX_RATE = 1500.0
ACCEL = 6000.0
JITTER = 10e-6   # s: an edge's timing error (the latency of another interrupt in progress)


def _tools_missing():
    """Say what is missing to build the firmware here (and cannot be installed), or ''."""
    needed = [Path('/usr/share/arduino/Arduino.mk'), Path('/usr/include/simavr/sim_avr.h')]
    if all(path.exists() for path in needed) and shutil.which('avr-gcc'):
        return ''
    if os.geteuid() != 0:
        return ('the firmware toolchain is not installed (scripts/test.sh installs it as root; '
                'or see scripts/build_firmware.sh)')
    return ''


@pytest.fixture(scope='session')
def firmware_elf():
    """Build the firmware (both roles) and the harness once for the session."""
    missing = _tools_missing()
    if missing:
        pytest.skip(missing)
    try:
        return build('both')
    except FirmwareError as error:
        pytest.fail(str(error))


class Host:
    """One end of a UART: TM1 lines out, decoded lines in (with their arrival time)."""

    def __init__(self, link):
        self.port = serial.Serial(str(link), 115200, timeout=0)
        self.sequence = Sequence()
        self.splitter = LineSplitter()
        self.messages = []

    def send(self, verb, *fields):
        self.port.write(encode(self.sequence.advance(), verb, *fields))

    def write(self, data):
        self.port.write(data)

    def poll(self):
        for line in self.splitter.feed(self.port.read(4096)):
            self.messages.append(decode(line))
        return self.messages

    def wait_for(self, predicate, timeout):
        """Poll until ``predicate(messages)`` is true; return whether it became so."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate(self.poll()):
                return True
            time.sleep(0.005)
        return predicate(self.poll())

    def close(self):
        self.port.close()


@pytest.fixture
def board(firmware_elf, tmp_path):
    """Start the firmware and open its two UARTs as a host: (harness, stepper, sensor)."""
    harness = Harness(firmware_elf, tmp_path / 'stepper', tmp_path / 'sensor')
    stepper, sensor = Host(tmp_path / 'stepper'), Host(tmp_path / 'sensor')
    yield harness, stepper, sensor
    stepper.close()
    sensor.close()
    harness.close()


def _states(messages):
    return [m for m in messages if m.verb == 'STATE']


def _commanded(harness):
    """Return the RATE/STOP lines as they reached the firmware: [(time s, clamped Hz)]."""
    rates = []
    for uart, at, text in harness.received:
        message = decode(text.encode('ascii'))
        if uart == '0' and message.verb in ('RATE', 'STOP'):
            rate = numbers(message, 1)[0] if message.verb == 'RATE' else 0.0
            rates.append((at, max(-MAX_RATE, min(MAX_RATE, rate))))
    return rates


def _run_profile(stepper, rate_at, duration, period=0.02):
    """Send RATE rate_at(t) every ``period`` s for ``duration`` s, then RATE 0."""
    start = time.monotonic()
    while (now := time.monotonic() - start) < duration:
        stepper.send('RATE', float(rate_at(now)))
        stepper.poll()
        time.sleep(max(0.0, period - (time.monotonic() - start - now)))
    stepper.send('RATE', 0.0)


def _settled(harness, stepper):
    """Wait (PINGs keep the watchdog quiet) until the board reports rate 0 for 0.3 s."""
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        stepper.send('PING')
        if stepper.wait_for(lambda m: len(_states(m)) > 3 and all(
                float(s.fields[0]) == 0.0 for s in _states(m)[-3:]), 0.1):
            break
    time.sleep(0.3)
    stepper.poll()
    return float(_states(stepper.messages)[-1].fields[0]) == 0.0


def _group_rates(steps, size=8):
    """Pulses in runs of one direction, cut into groups of ``size``: [(mid time, signed Hz)]."""
    groups, run = [], []
    for step in steps + [(None, 0, True)]:
        if run and (step[1] != run[-1][1] or step[0] is None or step[0] - run[-1][0] > 0.05):
            for i in range(0, len(run) - size, size):
                span = run[i + size][0] - run[i][0]
                groups.append(((run[i + size][0] + run[i][0]) / 2, run[i][1] * size / span,
                               span))
            groups.append(None)  # a run ends: no rate change is judged across it
            run = []
        if step[0] is not None:
            run.append(step)
    return groups


def test_the_step_count_is_the_integral_of_the_commanded_rates(board):
    """
    A move as stepper_pfm commands it (a new rate every 20 ms, ramped), out and back, at rest.

    The commands ramp at half the board's limit: a board following a staircase of rates lags
    each step by a triangle, the same up as down, and only moves within its ramp can be asked
    to match the integral.
    """
    harness, stepper, _ = board
    # Steps of 60 Hz every 20 ms (3000 Hz/s): each a step the board follows in 10 ms. The
    # sequence, not the clock, sets each rate, so a late line (the host stalled) only holds a
    # rate longer, which the integral counts too.
    step, hold = 60.0, 130  # 130 x 20 ms at 1500 Hz
    ramp = [step * k for k in range(1, int(MAX_RATE / step) + 1)]
    rates = (ramp + [MAX_RATE] * hold + ramp[::-1][1:] + [0.0] + [-r for r in ramp] +
             [-MAX_RATE] * (hold - 10) + [-r for r in ramp[::-1][1:]] + [0.0])
    for rate in rates:
        started = time.monotonic()
        stepper.send('RATE', rate)
        stepper.poll()
        time.sleep(max(0.0, 0.02 - (time.monotonic() - started)))
    assert _settled(harness, stepper)
    assert not [s for s in _states(stepper.messages) if s.fields[2] != 'OK'], \
        'the watchdog fired: the host (this test) stalled for 0.5 s'
    commanded = _commanded(harness)
    assert commanded[-1][1] == 0.0
    spans = list(zip(commanded, commanded[1:]))
    forward = sum(max(r, 0.0) * (t1 - t0) for (t0, r), (t1, _) in spans)
    backward = sum(-min(r, 0.0) * (t1 - t0) for (t0, r), (t1, _) in spans)
    steps = harness.steps
    out = sum(1 for _, sign, _ in steps if sign > 0)
    back = sum(1 for _, sign, _ in steps if sign < 0)
    assert forward > 4500 and backward > 4000  # the move happened, both ways
    # Within 0.1 %, and the one pulse a run from rest starts with (at its start, not after
    # one interval).
    assert abs(out - forward) <= 1e-3 * forward + 1, (out, forward)
    assert abs(back - backward) <= 1e-3 * backward + 1, (back, backward)
    assert all(enabled for _, _, enabled in steps)
    # The board's own count, as it reports it, is the pins' count.
    assert int(_states(stepper.messages)[-1].fields[1]) == out - back
    assert harness.behind == []  # paced to real time throughout


def test_the_pulses_never_exceed_the_rate_limit_nor_the_ramp_and_dir_leads_each_reversal(
        board):
    """Commands that jump (0 to 3000 Hz, to -1500 Hz, to 0): the board clamps and ramps."""
    harness, stepper, _ = board
    _run_profile(stepper, lambda t: 3000.0 if t < 0.8 else -1500.0, 1.6, period=0.05)
    assert _settled(harness, stepper)
    assert not [s for s in _states(stepper.messages) if s.fields[2] != 'OK'], \
        'the watchdog fired: the host (this test) stalled for 0.5 s'
    steps = harness.steps
    assert len(steps) > 1500
    groups = _group_rates(steps)
    rates = [g[1] for g in groups if g]
    assert max(abs(r) for r in rates) == pytest.approx(MAX_RATE, rel=0.01)  # it got there
    for group in filter(None, groups):
        _, rate, span = group
        # A group's span is off by at most one edge's jitter at each end.
        assert abs(rate) <= MAX_RATE * (1 + 2 * JITTER / span) * 1.0005, group
    for first, second in zip(groups, groups[1:]):
        if first and second:
            allowed = ACCEL * (second[0] - first[0]) * 1.02 + sum(
                abs(g[1]) * 2 * JITTER / g[2] for g in (first, second))
            assert abs(second[1] - first[1]) <= allowed, (first, second)
    # Ramped: from the start rate (100 Hz) to 1500 Hz takes 0.23 s at 6000 Hz/s, not less.
    commanded = _commanded(harness)
    reached = next(at for at, rate, _ in filter(None, groups) if rate > 0.97 * MAX_RATE)
    assert reached - commanded[0][0] > (0.97 * MAX_RATE - 100.0) / ACCEL * 0.97
    # Each DIR change comes between pulses: after the last one of the old direction, at least
    # 5 us (the TB6600's setup time) before the first of the new one.
    times = [at for at, _, _ in steps]
    changes = harness.dir_changes + [(float('inf'), None)]
    reversals = 0
    for (at, level), (following, _) in zip(changes, changes[1:]):
        before = [t for t in times if t < at]
        after = [s for s in steps if at < s[0] < following]
        if not after:
            continue  # no pulse in this direction (the outputs' set-up at power-on)
        assert after[0][0] - at >= 5e-6
        assert after[0][1] == (1 if level else -1), (at, level, after[0])
        if before:
            reversals += 1
            assert at - before[-1] > 1e-3  # not mid-run: the motor had slowed to a stop
    assert reversals == 1
    assert all(enabled for _, _, enabled in steps)


def test_the_watchdog_stops_the_pulses_when_the_host_goes_silent_and_reports_wdog(board):
    harness, stepper, _ = board
    _run_profile(stepper, lambda t: min(1000.0, 6000.0 * t), 0.6, period=0.1)
    # The last RATE above was 0: one more 1000 Hz, then silence.
    stepper.send('RATE', 1000.0)
    assert stepper.wait_for(lambda m: any(s.fields[2] == 'WDOG' for s in _states(m)), 2.0)
    time.sleep(0.3)
    last_command = _commanded(harness)[-1][0]
    last_pulse = harness.steps[-1][0]
    # Moving until the watchdog's 0.5 s, then one ramp-down (1000 Hz at 6000 Hz/s), no more.
    assert 0.5 < last_pulse - last_command < 0.5 + 1000.0 / ACCEL + 0.03
    assert [s for s in harness.steps if s[0] > last_command + 0.45] != []
    stepper.poll()
    assert float(_states(stepper.messages)[-1].fields[0]) == 0.0
    stepper.send('PING')  # a valid line clears the flag
    assert stepper.wait_for(lambda m: _states(m)[-1].fields[2] == 'OK', 1.0)


def _python_reason(line):
    """Return the reason the Python side gives for refusing ``line``."""
    try:
        message = decode(line)
    except ProtocolError as error:
        return str(error)
    if message.verb == 'RATE':
        try:
            (rate,) = numbers(message, 1)
        except ProtocolError as error:
            return str(error)
        return 'RATE must be finite' if rate != rate or abs(rate) == float('inf') else None
    return f'unknown command {message.verb}'


BAD_LINES = [
    b'TM1,7,RATE,500*00',                                   # a wrong checksum
    b'TM1,7,RATE,5',                                        # truncated: no checksum
    b'TM1,7,RATE,500*G1',                                   # a garbled checksum
    b'TM1,28,RATE,600*3a',                                  # lower-case hex
    encode(3, 'RATE', 500.0).replace(b'TM1', b'TM2'),      # another version ...
    b'TM1,7,RA\xffTE,500*11',                               # not ASCII
    encode(4, 'RATE', 'fast'),
    encode(5, 'RATE', 'inf'),
    encode(6, 'RATE', ' 500'),                              # float() would take it
    encode(7, 'RATE'),
    encode(8, 'JUMP', 500.0),
    b'TM1,65536,RATE,500*%02X' % 0,                        # fixed below
]


def test_garbled_overlong_bad_checksum_and_wrong_version_lines_are_refused_and_nothing_moves(
        board):
    harness, stepper, _ = board
    from tether_mpc.core.protocol import checksum
    lines = BAD_LINES[:-1] + [b'TM1,65536,RATE,500*%02X' % checksum('TM1,65536,RATE,500')]
    # The TM2 line's checksum is the TM1 one: fix it so that only the version is wrong.
    body = lines[4][:lines[4].rindex(b'*')]
    lines[4] = body + b'*%02X\n' % checksum(body)
    lines = [line if line.endswith(b'\n') else line + b'\n' for line in lines]
    overlong = b'TM1,9,RATE,' + b'1' * 300 + b'*00\n'
    for line in lines + [overlong]:
        stepper.write(line)
        expected = (f'line too long ({len(overlong) - 1} bytes)' if line is overlong
                    else _python_reason(line))
        assert expected is not None
        expected = expected.replace(',', ';').replace('*', '#')[:80]
        assert stepper.wait_for(lambda m: [x for x in m if x.verb == 'ERR'], 2.0), line
        assert [x.fields for x in stepper.messages if x.verb == 'ERR'] == [(expected,)], line
        stepper.messages.clear()
    time.sleep(0.3)
    assert harness.steps == []
    assert all(level == 1 for _, level in harness.ena_changes)  # ENA never energised
    # And a valid line after all that is taken.
    stepper.send('RATE', 300.0)
    assert stepper.wait_for(lambda m: _states(m) and _states(m)[-1].fields[0] == '300', 2.0)
    stepper.send('STOP')
    assert stepper.wait_for(lambda m: harness.ena_changes[-1][1] == 1 and len(
        harness.ena_changes) >= 2, 2.0)
    time.sleep(0.1)
    stopped = harness.ena_changes[-1][0]
    assert all(enabled for _, _, enabled in harness.steps)  # no pulse while ENA is off
    assert all(at < stopped for at, _, _ in harness.steps)


def test_the_sensor_board_converts_as_the_datasheet_and_the_python_side_do(board):
    harness, _, sensor = board
    d1, d2 = raw_for(180000.0)
    harness.set_raw(d1, d2)
    assert sensor.wait_for(lambda m: [x for x in m if x.verb == 'PT' and
                                      x.fields[0] != '399980'][-3:-2], 3.0)
    readings = [x for x in sensor.messages if x.verb == 'PT' and x.fields[0] != '399980']
    pressure, temperature = compensate(d1, d2, PROM)
    assert numbers(readings[-1], 2) == [pressure, temperature]
    stamps = [at for uart, at, _ in harness.received if uart == '1']
    assert stamps == []  # nothing sent to it yet
    sensor.send('MODE', 'RAW')
    assert sensor.wait_for(lambda m: m[-1].verb == 'RAW', 2.0)
    assert numbers(sensor.messages[-1], 2, int) == [d1, d2]
    sensor.send('PROM?')
    assert sensor.wait_for(lambda m: [x for x in m if x.verb == 'PROM'], 2.0)
    prom = numbers(next(x for x in sensor.messages if x.verb == 'PROM'), 7, int)
    assert prom == PROM
    check_prom(prom)
    sensor.send('MODE', 'HEX')
    assert sensor.wait_for(lambda m: [x for x in m if x.verb == 'ERR'], 2.0)
    assert next(x for x in sensor.messages if x.verb == 'ERR').fields == (
        'MODE must be PT or RAW',)


def test_a_missing_sensor_and_a_bad_prom_are_reported_and_retried_never_a_hang(board):
    harness, stepper, sensor = board
    assert sensor.wait_for(lambda m: [x for x in m if x.verb == 'PT'], 3.0)
    harness.set_present(False)
    assert sensor.wait_for(lambda m: m[-1].verb == 'ERR', 2.0)
    assert sensor.messages[-1].fields == (
        'sensor not answering on I2C (address 0x76); retrying',)
    sensor.messages.clear()
    # Retried each second; the other role (the stepper, same CPU) answers all the while.
    started = time.monotonic()
    while time.monotonic() - started < 2.2:
        stepper.send('PING')
        stepper.poll()
        sensor.poll()
        time.sleep(0.1)
    errors = [x for x in sensor.messages if x.verb == 'ERR']
    assert 2 <= len(errors) <= 3 and not [x for x in sensor.messages if x.verb == 'PT']
    assert len(_states(stepper.messages)) >= 15
    sensor.send('PROM?')  # no PROM while the sensor is away
    assert sensor.wait_for(lambda m: m[-1].verb == 'ERR' and 'no PROM' in m[-1].fields[0], 2.0)
    # Back with a PROM whose CRC is wrong: refused, no readings.
    harness.set_prom([PROM[0] ^ 0x1000] + PROM[1:])
    harness.set_present(True)
    assert sensor.wait_for(lambda m: m[-1].verb == 'ERR' and 'CRC' in m[-1].fields[0], 2.0)
    assert sensor.messages[-1].fields[0].startswith('PROM CRC mismatch: stored 0x')
    sensor.messages.clear()
    harness.set_prom(PROM)
    assert sensor.wait_for(lambda m: [x for x in m if x.verb == 'PT'], 3.0)


def test_a_port_unplugged_mid_move_is_reopened_by_the_link_and_the_motor_stopped(
        firmware_elf, tmp_path):
    """The nodes' SerialLink on the firmware's UART: the pty goes for 1.5 s, then returns."""
    harness = Harness(firmware_elf, tmp_path / 'stepper')
    connects, faults = [], []
    link = SerialLink(str(tmp_path / 'stepper'), silence_timeout=0.5,
                      on_connect=lambda port: (connects.append(time.monotonic()),
                                               port.send('STOP')))
    try:
        def serve(seconds, rate=None):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                if rate is not None:
                    link.send('RATE', rate)
                faults.extend(kind for kind, _ in link.poll()[1])
                time.sleep(0.05)
        serve(0.3)
        serve(1.0, 800.0)
        moving = len(harness.steps)
        assert moving > 300 and connects
        harness.unplug(0, 1.5)
        serve(3.0, 800.0)  # the host keeps asking; the link reopens when the port is back
        assert [plugged for _, _, plugged in harness.plugs] == [False, True]
        unplugged_at, plugged_at = harness.plugs[0][1], harness.plugs[1][1]
        assert 'port' in faults and len(connects) == 2
        # Unplugged: the board's watchdog stopped the motor (0.5 s and a ramp-down) ...
        stopped = [at for at, _, _ in harness.steps if unplugged_at < at < plugged_at]
        assert stopped and max(stopped) - unplugged_at < 0.5 + 800.0 / ACCEL + 0.05
        # ... and the first line after the reconnection is the link's STOP.
        after = [text for uart, at, text in harness.received if at > plugged_at]
        assert after and decode(after[0].encode('ascii')).verb == 'STOP'
        assert harness.steps[-1][0] > plugged_at  # and the move goes on
    finally:
        link.close()
        harness.close()
