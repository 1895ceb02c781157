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

"""Preparing a run (parameters, cast) and scoring it from recorded messages, without ROS."""

from pathlib import Path
import subprocess

import numpy as np
import pytest
from tether_mpc.core.settings import SettingsError
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import read_parameter_file
from tether_mpc.io.runs import read_samples
from tether_mpc.io.runs import rebuild_run
from tether_mpc.io.runs import write_samples
from tether_mpc.tools.prepare import prepare
from tether_mpc.tools.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
CAST = ROOT / 'config' / 'casts' / 'tank.yaml'


def test_prepare_writes_every_node_keyed_for_any_namespace_with_the_cast(tmp_path):
    duration = prepare(str(tmp_path), str(CAST), [str(ROOT / 'config' / 'tank.yaml')],
                       ['dmc_controller.mode=paper'], start_delay=1.5)
    assert duration == pytest.approx(28.0)
    text = (tmp_path / 'params.yaml').read_text()
    assert "'/**/dmc_controller':" in text and "'/**/sim_plant':" in text
    nodes = read_parameter_file(tmp_path / 'params.yaml')
    assert nodes['dmc_controller']['mode'] == 'paper'
    assert nodes['/**']['depth_per_pulse'] == 1e-4
    assert nodes['trajectory_publisher']['cast_file'] == str(tmp_path / 'cast.yaml')
    assert nodes['trajectory_publisher']['start_delay'] == 1.5
    assert (tmp_path / 'cast.yaml').read_text() == CAST.read_text()


def test_prepare_refuses_what_a_node_would_refuse(tmp_path):
    with pytest.raises(SettingsError, match='control_horizon'):
        prepare(str(tmp_path), str(CAST), [], ['dmc_controller.control_horizon=500'])
    with pytest.raises(SettingsError, match='unknown parameter'):
        prepare(str(tmp_path), str(CAST), [], ['stepper_pfm.max_speed=3'])


def test_run_cast_script_stops_on_bad_input_before_starting_anything(tmp_path):
    result = subprocess.run(
        ['bash', str(ROOT / 'scripts' / 'run_cast.sh'), '--cast', str(CAST), '--out',
         str(tmp_path), '--set', 'dmc_controller.control_horizon=500'],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert 'control_horizon: 500 moves is above the maximum 50' in result.stderr
    assert 'started' not in result.stdout


def test_offline_refuses_a_sensor_period_other_than_the_control_period():
    with pytest.raises(SettingsError, match='sample_period'):
        simulate({'segments': [{'depth': 0.1}]},
                 collect_parameters([], ['sim_plant.sample_period=0.02']))


def test_a_run_rebuilt_from_messages_scores_like_the_run_itself(tmp_path):
    run = simulate({'segments': [{'depth': 0.5, 'hold_time': 2.0}, {'depth': 0.0}]})
    start = 1000.0  # receive times: the plan starts at 1000 s, messages arrive a bit late
    t = start + run.time
    records = {'depth': list(zip(t + 0.002, run.measured_depth)),
               'true_depth': list(zip(t + 0.001, run.true_depth)),
               'setpoint': list(zip(t, run.setpoint)),
               'pulse_rate': list(zip(t + 0.004, run.pulse_rate))}
    holds = [(start + a, start + b) for a, b in _hold_spans(run)]
    rebuilt = rebuild_run(records, holds, start, start + run.time[-1] + 0.05,
                          run.max_pulse_rate)
    assert rebuilt.time.size == run.time.size
    assert np.allclose(rebuilt.pulse_rate, run.pulse_rate)
    # Scored at the depth's arrival (2 ms late here): at 0.6 m/s that is 1.2 mm of setpoint.
    assert np.max(np.abs(rebuilt.setpoint - run.setpoint)) < 0.6 * 0.002 + 1e-4
    assert np.array_equal(rebuilt.hold_mask, run.hold_mask)
    write_samples(rebuilt, tmp_path / 'samples.csv')
    back = read_samples(tmp_path / 'samples.csv', run.max_pulse_rate)
    assert np.allclose(back.true_depth, rebuilt.true_depth, atol=1e-6)


def _hold_spans(run):
    edges = np.flatnonzero(np.diff(np.concatenate([[0], run.hold_mask.astype(int), [0]])))
    return [(run.time[a], run.time[b - 1] + 0.025) for a, b in zip(edges[::2], edges[1::2])]


def _keep_logs(out):
    """Run stack_keep_logs 10 (as start_buoy.sh does before it starts anything) on ``out``."""
    keep = 'source "$1" && STACK_OUT="$2" && stack_keep_logs 10'
    return subprocess.run(['bash', '-c', keep, 'start_buoy.sh',
                           str(ROOT / 'scripts' / 'lib' / 'stack.sh'), str(out)],
                          capture_output=True, text=True, timeout=30)


def test_a_restart_keeps_the_previous_runs_logs_and_those_of_the_ten_latest_runs(tmp_path):
    logs = tmp_path / 'logs'
    logs.mkdir()
    (logs / 'stepper_pfm.log').write_text('the crash\n')
    (logs / 'recorder.log').write_text('')
    older = [tmp_path / f'logs-202601{day:02d}-000000' for day in range(1, 11)]
    for folder in older:
        folder.mkdir()
    (tmp_path / 'logs-mine').mkdir()  # not a name it gives: left alone
    result = _keep_logs(tmp_path)
    assert result.returncode == 0, result.stderr
    assert logs.is_dir() and not any(logs.iterdir())  # stack_spawn's logs start there afresh
    new = sorted(set(tmp_path.glob('logs-2*')) - set(older))
    assert len(new) == 1 and (new[0] / 'stepper_pfm.log').read_text() == 'the crash\n'
    assert len(new[0].name) == len('logs-yyyymmdd-HHMMSS')
    assert f"start_buoy: the previous run's logs are in {new[0]}" in result.stderr
    assert not older[0].exists() and all(folder.is_dir() for folder in older[1:])
    assert f'start_buoy: removed {older[0]}' in result.stderr
    assert (tmp_path / 'logs-mine').is_dir()
    # Empty logs (a start refused, or --log-stdout): nothing to keep, nothing removed.
    (logs / 'recorder.log').write_text('')
    result = _keep_logs(tmp_path)
    assert result.returncode == 0 and result.stderr == ''
    assert (logs / 'recorder.log').exists()
    # A second restart, maybe within the same second: a folder of its own all the same.
    (logs / 'recorder.log').write_text('second\n')
    result = _keep_logs(tmp_path)
    assert result.returncode == 0, result.stderr
    kept = sorted(tmp_path.glob('logs-2*'))
    assert len(kept) == 10 and not older[1].exists() and new[0] in kept
    assert (kept[-1] / 'recorder.log').read_text() == 'second\n'


def test_deadlines_stretch_by_the_time_scale_the_session_measured(monkeypatch):
    from tether_mpc import stack
    monkeypatch.setenv(stack.TIME_SCALE_VARIABLE, '2.5')
    assert stack.time_scale() == 2.5 and stack.scaled(4.0) == 10.0
    for bad in ('0.5', 'nan', 'fast', '1000'):
        monkeypatch.setenv(stack.TIME_SCALE_VARIABLE, bad)
        with pytest.raises(ValueError, match=stack.TIME_SCALE_VARIABLE):
            stack.time_scale()
    # Measured where unset, and kept for the processes the session starts.
    monkeypatch.delenv(stack.TIME_SCALE_VARIABLE)
    monkeypatch.setattr(stack, 'CALIBRATION_REFERENCE', 1e-9)  # any machine is slower
    assert stack.time_scale() == stack.MAX_TIME_SCALE
    assert float(stack.os.environ[stack.TIME_SCALE_VARIABLE]) == stack.MAX_TIME_SCALE
    monkeypatch.setattr(stack, 'CALIBRATION_REFERENCE', 1e9)  # or faster: never below 1
    assert stack.measure_time_scale(workers=2, repeats=1) == 1.0


def test_logs_are_rotated_by_size_while_their_process_goes_on_writing(tmp_path):
    logs = tmp_path / 'logs'
    logs.mkdir()
    script = (f'source {ROOT / "scripts" / "lib" / "stack.sh"}; STACK_OUT={tmp_path}; '
              # A writer with O_APPEND, as stack_spawn starts a node: 40 lines of 100 bytes,
              # the logs rotated past 900 bytes, keeping 2 old ones, after every 5 lines.
              'exec 3>>"$STACK_OUT/logs/node.log"; '
              'for i in $(seq 1 40); do printf "%099d\\n" "$i" >&3; '
              '  if [ $(( i % 5 )) = 0 ]; then stack_rotate_logs 900 2; fi; done; '
              'echo written >&3; ls "$STACK_OUT/logs"')
    result = subprocess.run(['bash', '-c', script], capture_output=True, text=True,
                            timeout=30)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['node.log', 'node.log.1', 'node.log.2']
    assert (logs / 'node.log').read_text() == 'written\n'  # the writer went on at its start
    for old in ('node.log.1', 'node.log.2'):
        assert (logs / old).stat().st_size <= 900 + 5 * 100
    assert int((logs / 'node.log.1').read_text().split()[-1]) == 40  # the newest lines
    assert int((logs / 'node.log.2').read_text().split()[-1]) == 30
