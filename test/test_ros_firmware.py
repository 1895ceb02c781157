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

import pytest
from std_msgs.msg import Float64
from test_firmware import firmware_elf  # noqa: F401 (a fixture)
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import load_cast
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import Probe
from tether_mpc.stack import processes_of
from tether_mpc.stack import run_cast_script
from tether_mpc.stack import Stack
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
