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


"""The running stack in a swell: sim_plant's buoy/imu into dmc_controller's compensation."""

import json
from pathlib import Path
import re

import pytest
from tether_mpc.core.dmc import PAPER
from tether_mpc.io.params import collect_parameters
from tether_mpc.stack import node_log
from tether_mpc.stack import run_cast_script
from tether_mpc.tools.sim import simulate
import yaml

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[1] / 'config'
# The moderate sea on a cast short enough for one process test: from 1.5 m down to 2.5 m and
# a 10 s hold. The heave model warms up on the IMU during the stack's start delay; offline
# runs the same swell with as much IMU before the cast (imu_lead, from sim_plant's log).
CAST = {'start_depth': 1.5, 'segments': [{'depth': 2.5, 'move_time': 4.0, 'hold_time': 10.0}]}
SETS = ['dmc_controller.heave_warmup=10.0', 'sim_plant.initial_depth=1.5']


def test_the_moderate_sea_cast_online_is_compensated_as_offline(tmp_path):
    cast = tmp_path / 'sea_cast.yaml'
    cast.write_text(yaml.safe_dump(CAST))
    out = tmp_path / 'run'
    params = [CONFIG / 'bench.yaml', CONFIG / 'sea_moderate.yaml']
    arguments = ['--cast', str(cast), '--out', str(out), '--start-delay', '14.0']
    for path in params:
        arguments += ['--params', str(path)]
    for assignment in SETS:
        arguments += ['--set', assignment]
    result = run_cast_script(*arguments, timeout=90)
    assert result.returncode == 0, result.stdout + result.stderr
    online = json.loads((out / 'summary.json').read_text())
    lead = float(re.search(r'the cast starts at plant time ([0-9.]+) s',
                           node_log(out / 'logs', 'sim_plant')).group(1))
    assert lead > 10.0  # the heave model was warm before the cast
    parameters = collect_parameters(params, SETS)
    offline = simulate(CAST, parameters, imu_lead=lead).summary
    paper = simulate(CAST, parameters, PAPER, imu_lead=lead).summary
    assert offline['heave_compensation'] and offline['hold_rmse_m'] < 0.2 * paper['hold_rmse_m']
    # Within 25 % of offline on the hold (issue 15), and far better than pressure alone.
    assert online['hold_rmse_m'] == pytest.approx(offline['hold_rmse_m'], rel=0.25), (
        online['hold_rmse_m'], offline['hold_rmse_m'], lead)
    assert online['hold_rmse_m'] < 0.25 * paper['hold_rmse_m']
    assert online['max_abs_pulse_rate_hz'] <= 1500.0
    log = (out / 'logs' / 'dmc_controller.log').read_text()
    assert 'heave compensation on' in log and 'heave compensation off' not in log
    assert 'stall' not in (out / 'logs' / 'stepper_pfm.log').read_text()
