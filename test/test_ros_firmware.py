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

"""The nodes on the boards' real firmware (the Mega 2560 ELF under simavr), over DDS."""

import json
from pathlib import Path
import re
import signal
import subprocess
import time

import numpy as np
import pytest
from std_msgs.msg import Float64
from test_firmware import firmware_elf  # noqa: F401 (a fixture)
from tether_mpc.core.protocol import decode
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import load_cast
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import last
from tether_mpc.stack import node_log
from tether_mpc.stack import Probe
from tether_mpc.stack import processes_of
from tether_mpc.stack import run_cast_script
from tether_mpc.stack import scaled
from tether_mpc.stack import Stack
from tether_mpc.stack import start_cast_script
from tether_mpc.tools.firmware import Harness
from tether_mpc.tools.sim import simulate

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def test_a_cast_through_the_firmware_tracks_as_with_sim_plant(
        firmware_elf, tmp_path):  # noqa: F811 (the fixture)
    """stepper_pfm and depth_sensor (raw D1/D2 + PROM) on the firmware's two UARTs."""
    out = tmp_path / 'run'
    # The tank profile, shortened to 12 s as the emulated-boards cast is: down, a hold, up.
    plan = tmp_path / 'cast.yaml'
    plan.write_text('{start_depth: 0.0, segments: [{depth: 0.5, move_time: 6.0, hold_time: 2.0}, '
                    '{depth: 0.0, move_time: 4.0}]}')
    result = run_cast_script('--firmware', '--cast', str(plan),
                             '--params', str(CONFIG / 'tank.yaml'), '--set',
                             'depth_sensor.sensor_output=raw', '--out', str(out),
                             '--start-delay', '1.0')
    assert result.returncode == 0, result.stdout + result.stderr
    online = json.loads((out / 'summary.json').read_text())
    offline = simulate(load_cast(plan), collect_parameters([CONFIG / 'tank.yaml'])).summary
    assert online['mse_m2'] == pytest.approx(offline['mse_m2'], rel=0.25)
    # The board converts as often as the sensor can (about every 18 ms), not at the sample
    # period of sim_plant: more readings, none fewer.
    assert online['samples'] >= offline['samples'] - 3
    assert online['pulses'] == pytest.approx(offline['pulses'], rel=0.1)
    logs = {name: (out / 'logs' / f'{name}.log').read_text()
            for name in ('stepper_pfm', 'depth_sensor', 'firmware')}
    assert 'stepper board connected' in logs['stepper_pfm']
    assert 'sensor board connected' in logs['depth_sensor'] and '(raw readings)' in \
        logs['depth_sensor']
    assert 'the board reports' not in logs['stepper_pfm']  # its STATE agreed throughout
    assert not [line for line in logs['depth_sensor'].splitlines()
                if 'WARN' in line and '[depth_sensor]' in line]
    assert 'fell' not in logs['firmware'] and 'Traceback' not in logs['firmware']
    assert 'all nodes stopped' in result.stdout
    assert processes_of(out) == []


def test_a_sensor_that_does_not_answer_on_i2c_takes_the_sensor_timeout_path(
        firmware_elf, stacks, tmp_path):  # noqa: F811 (the fixture)
    harness = Harness(firmware_elf, uart1=tmp_path / 'sensor', absent=True)
    stacks.append(harness)
    stack = Stack(tmp_path / 'run', '/absent_sensor', nodes=('depth_sensor',),
                  sets=[f'depth_sensor.port={tmp_path / "sensor"}',
                        'depth_sensor.sensor_output=raw'])
    stacks.append(stack)
    probe = Probe('/absent_sensor', 'absent_sensor_probe')
    stacks.append(probe)
    depths = probe.record(Float64, 'depth', SENSOR_QOS)
    log = lambda: stack.log('depth_sensor')  # noqa: E731
    # The node warns of the silence, and of the board's ERR (retried each second).
    assert probe.spin_until(lambda: 'no valid pressure reading' in log() and
                            'sensor not answering on I2C (address 0x76)' in log(), 20.0), log()
    assert depths == []
    # The sensor comes back: the node reads it (its PROM, checked, then raw readings).
    harness.set_present(True)
    assert probe.spin_until(lambda: len(depths) > 20, 20.0), log()
    assert stack.processes['depth_sensor'].poll() is None


def _board_notes(log):
    """Return ``(board time s, text)`` of the firmware log's notes (tools.firmware)."""
    return [(float(at), text) for at, text in
            re.findall(r'^(\d+\.\d+) s \(board time\): (.*)$', log, re.MULTILINE)]


def test_the_stepper_port_unplugged_mid_cast_the_nodes_reconnect_stop_and_finish(
        firmware_elf, stacks, tmp_path):  # noqa: F811 (the fixture)
    """Through the firmware under the five nodes: the stepper UART's pty goes mid-descent."""
    out = tmp_path / 'run'
    plan = tmp_path / 'cast.yaml'
    plan.write_text('{start_depth: 0.0, segments: [{depth: 0.5, move_time: 8.0, '
                    'hold_time: 4.0}]}')
    probe = Probe('/fw_unplug', 'unplug_probe')
    stacks.append(probe)
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    script = start_cast_script(out, '--firmware', '--namespace', 'fw_unplug', '--cast',
                               str(plan), '--params', str(CONFIG / 'tank.yaml'),
                               '--start-delay', '1.0')
    stacks.append(script)
    stepper_log = lambda: node_log(out / 'logs', 'stepper_pfm')  # noqa: E731
    firmware_log = lambda: (out / 'logs' / 'firmware.log').read_text()  # noqa: E731
    try:
        board = subprocess.run(['pgrep', '-f', f'tether_mpc.tools.firmware.*{out}'],
                               capture_output=True, text=True).stdout.split()
        assert len(board) == 1, board
        # Mid-descent, the motor turning: the stepper UART unplugged for 1.5 s.
        assert probe.spin_until(lambda: last(rates, 0.0) > 300.0, 10.0), stepper_log()
        subprocess.run(['kill', '-USR1', board[0]], check=True)
        unplugged = time.monotonic()
        assert probe.spin_until(lambda: stepper_log().count('stepper board connected') >= 2,
                                10.0), stepper_log()
        reconnected = time.monotonic()
        # The cast goes on: the motor turns again after the reconnection.
        assert probe.spin_until(lambda: [rate for at, rate in rates
                                         if at > reconnected and rate > 100.0], 5.0)
        output, _ = script.communicate(timeout=scaled(60))
    finally:
        if script.poll() is None:
            script.send_signal(signal.SIGINT)
            script.communicate(timeout=scaled(30))
    assert script.returncode == 0, output  # the cast done and scored
    # The nodes: the port lost, then found again, the motor stopped on reconnecting.
    stepper = stepper_log()
    assert 'stepper board:' in stepper and ('lost' in stepper or 'cannot open' in stepper)
    assert stepper.count('stepper board connected') == 2
    assert 'motor stopped' in stepper.split('stepper board connected')[2].splitlines()[0]
    # winch/pulse_rate: 0 while the board was away, before the motor turned again.
    resumed = min(at for at, rate in rates if at > reconnected and rate > 100.0)
    assert 0.0 in [rate for at, rate in rates if unplugged < at < resumed]
    # At the board: the port went and came back, the host's first line then was STOP, and
    # the driver was released by it (the watchdog had held it energised) ...
    notes = _board_notes(firmware_log())
    texts = [text for _, text in notes]
    assert texts.count('UART0 unplugged (its pseudo-terminal closed)') == 1, texts
    assert texts.count('UART0 plugged back in (a new pseudo-terminal)') == 1, texts
    unplug_at, plug_at = (at for at, text in notes if text.startswith(('UART0 unplugged',
                                                                       'UART0 plugged')))
    first = [(at, text) for at, text in notes if text.startswith('UART0: the first line')]
    assert len(first) == 1 and first[0][0] > plug_at
    line = first[0][1].split(': ', 2)[2]
    assert decode(line.encode('ascii')).verb == 'STOP'
    released = [at for at, text in notes if text.endswith('released (ENA high)')]
    energised = [at for at, text in notes if text.endswith('energised (ENA low)')]
    assert not [at for at in released if unplug_at < at < first[0][0]]
    assert [at for at in released if 0.0 <= at - first[0][0] < 0.01], notes
    # ... and energised again by the next move: the cast went on through the firmware.
    assert [at for at in energised if at > first[0][0]], notes
    # The payload at its target: the last second of the hold within 1 cm of 0.5 m.
    samples = np.genfromtxt(out / 'samples.csv', delimiter=',', names=True)
    final = samples['depth_m'][samples['time_s'] > samples['time_s'][-1] - 1.0]
    assert abs(np.mean(final) - 0.5) < 0.01, final
    assert 'fell' not in firmware_log() and 'Traceback' not in firmware_log()
    assert processes_of(out) == []
