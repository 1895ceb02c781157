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


"""The offline simulator: the shipped runs' acceptance figures and the command line (no ROS)."""

import json
from pathlib import Path
import subprocess
import sys

import pytest

from tether_mpc.core.dmc import DMC
from tether_mpc.core.dmc import PAPER
from tether_mpc.tools.compare import compare
from tether_mpc.tools.compare import run_shipped
from tether_mpc.tools.sim import main
from tether_mpc.tools.sim import simulate
from tether_mpc.tools.spread import BOUNDS
from tether_mpc.tools.spread import ensemble_ratios
from tether_mpc.tools.spread import shipped_ensembles
from tether_mpc.tools.spread import TARGET

SHIPPED = {name: (table2, runs) for name, table2, runs in run_shipped()}
# The paper's controller saturates and limit-cycles on noisy depth, so rounding (another BLAS
# kernel, another CPU) sends it down another path: its figures are compared as the mean of an
# ensemble of runs nudged at 1e-12, dmc's (unmoved by the nudges) as one run. The bounds, the
# targets but where they are out of physical reach, are in tools/spread.py with their margins.
ENSEMBLES = {name: figures for name, _, figures in shipped_ensembles()}


@pytest.mark.parametrize('name', sorted(SHIPPED))
def test_dmc_beats_the_paper_on_every_shipped_run(name):
    table2, runs = SHIPPED[name]
    figures = ENSEMBLES[name]
    mse_bound, tv_bound = BOUNDS.get(name, TARGET)
    assert figures['true_mse_ratio'] < mse_bound
    assert figures['pulse_rate_tv_ratio'] < tv_bound
    assert figures['dmc_summary'] == runs[DMC].summary  # the ensemble's first run is the run
    if table2 is not None:
        assert runs[DMC].summary['mse_m2'] < table2


def test_the_deep_cast_holds_at_max_depth_offline_as_the_running_stack_does():
    # The winch driver runs between the controller and the plant offline too: at the 10 m hold
    # its envelope refuses paying out further, so the payload does not sag below max_depth.
    from tether_mpc.io.params import collect_parameters
    from tether_mpc.io.params import config_dir
    from tether_mpc.io.params import load_cast
    folder = config_dir()
    for mode in (DMC, PAPER):
        run = simulate(load_cast(folder / 'casts/deep.yaml'),
                       collect_parameters([folder / 'bench.yaml']), controller=mode)
        assert run.true_depth.max() <= 10.0 + 0.03, mode
        first_hold = (run.time >= 16.0) & (run.time < 21.0)
        assert abs(run.true_depth[first_hold] - 10.0).max() < 0.05, mode
        reasons = ' '.join(reason for _, reason in run.safety_holds)
        assert 'at the maximum depth' in reasons or 'at the cable-out limit' in reasons


def test_paper_mode_thrashes_between_the_limits_on_noisy_depth():
    _, runs = SHIPPED['tank test 1, no disturbance']
    rate = runs[PAPER].commanded_rate
    import numpy as np
    reversals = np.sum(np.abs(np.diff(rate)) > 1000.0)
    assert reversals > 0.2 * rate.size  # most steps swing by more than 1000 Hz


def test_runs_repeat_exactly_with_a_seed_and_differ_without():
    plan = {'segments': [{'depth': 1.0, 'move_time': 5.0, 'hold_time': 2.0}]}
    a, b = simulate(plan, seed=4), simulate(plan, seed=4)
    c = simulate(plan, seed=5)
    assert a.summary == b.summary
    assert a.summary['mse_m2'] != c.summary['mse_m2']


REQUIRED = {'mse_m2', 'true_mse_m2', 'rmse_m', 'max_abs_error_m', 'max_abs_pulse_rate_hz',
            'pulse_rate_tv_hz', 'pulses', 'samples', 'duration_s', 'controller'}


def test_cli_prints_the_json_summary_and_writes_a_plot(tmp_path, capsys):
    plot = tmp_path / 'run.png'
    status = main(['--cast', 'config/casts/tank.yaml', '--params', 'config/tank.yaml',
                   '--controller', 'paper', '--set', 'sim_plant.displacement_times=[14.0]',
                   '--set', 'sim_plant.displacement_offsets=[0.05]',
                   '--set', 'sim_plant.displacement_durations=[1.0]', '--seed', '3',
                   '--json', '--plot', str(plot)])
    assert status == 0
    summary = json.loads(capsys.readouterr().out)
    assert REQUIRED <= set(summary)
    assert summary['controller'] == 'paper' and summary['seed'] == 3
    assert summary['duration_s'] == pytest.approx(28.0)
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


@pytest.mark.parametrize('arguments, message', [
    (['--cast', 'missing.yaml'], 'cannot read cast plan missing.yaml'),
    (['--cast', 'config/casts/deep.yaml', '--params', 'config/tank.yaml'],
     'past the maximum depth 1.3'),
    (['--cast', 'config/casts/tank.yaml', '--set', 'dmc_controller.control_horizon=0'],
     'control_horizon: 0 moves is below the minimum 1'),
    (['--cast', 'config/casts/tank.yaml', '--set', 'nobody.x=1'], "unknown node 'nobody'"),
])
def test_cli_refuses_bad_input_with_exit_status_2(arguments, message, capsys):
    assert main(arguments) == 2
    assert message in capsys.readouterr().err


def test_module_runs_as_a_program():
    result = subprocess.run(
        [sys.executable, '-m', 'tether_mpc.tools.sim', '--cast', 'config/casts/tank.yaml',
         '--params', 'config/tank.yaml'], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert 'true_mse_m2' in result.stdout


def _alias_bomb(levels=9):
    lines = ['a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]']
    lines += [f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']'
              for i in range(1, levels)]
    return '\n'.join(lines) + f'\nsegments: [{{depth: 1.0, hold_time: *a{levels - 1}}}]\n'


@pytest.mark.parametrize('cast, arguments, message', [
    ('segments: [{depth: 1.0, move_time: 1e-300}]', [], 'move_time 1e-300 s is too short'),
    ('segments: [{depth: 1.0, move_time: 1e308}]', [], 'move_time 1e+308 s is too long'),
    ('segments: [{depth: 1.0, hold_time: ' + '9' * 330 + '}]', [], 'is too large a number'),
    (b'segments: [{depth: 1.0}]  # \xe9t\xe9\n', [], 'is not UTF-8 text'),
    ('[' * 100000, [], 'larger than the 65536 bytes accepted'),
    ('[' * 60000, [], 'nested more than 64 levels deep'),
    (_alias_bomb(), [], 'more than 20000 values once its aliases are expanded'),
    ('segments: [{depth: -0.0}]', [], 'it takes no time'),
    ('segments: [{depth: 1.0}]', ['--duration', '1e-9'], 'shorter than the two control periods'),
    ('segments: [{depth: 1.0}]', ['--duration', '1e7'], 'more than the 2000000 simulated'),
    ('segments: [{depth: 1.0}]', ['--plot', '/nonexistent/x.png'],
     'cannot write the plot /nonexistent/x.png'),
])
def test_cli_refuses_hostile_input_in_one_line_with_exit_status_2(cast, arguments, message,
                                                                  tmp_path, capsys):
    path = tmp_path / 'cast.yaml'
    path.write_bytes(cast if isinstance(cast, bytes) else cast.encode())
    assert main(['--cast', str(path)] + arguments) == 2
    error = capsys.readouterr().err
    assert message in error
    assert error.startswith('error: ') and error.count('\n') == 1 and len(error) < 300


def test_compare_and_plotting_refuse_what_they_cannot_read_or_write(tmp_path, capsys):
    from tether_mpc.tools.compare import main as compare_main
    from tether_mpc.tools.run_figure import main as plotting_main
    cast = tmp_path / 'cast.yaml'
    cast.write_text('segments: [{depth: 0.2, move_time: 2.0}]\n')
    assert compare_main(['--cast', str(cast), '--plot', '/nonexistent/x.png']) == 2
    assert 'cannot write the output' in capsys.readouterr().err
    assert plotting_main([str(tmp_path)]) == 2  # not a run folder
    error = capsys.readouterr().err
    assert error.startswith('error: cannot read parameter file') and error.count('\n') == 1


# The controller's model gain off by x0.5 and x2 (what identify measured, and where dmc mode's
# online estimate starts): dmc mode learns the plant and still meets the targets, paper mode
# (which does not learn) on the same plant and seed. The problem measured before the estimate:
# dmc 8.1x (x0.5) and 1.4x (x2) the paper's true MSE on this run.
@pytest.mark.parametrize('factor', [0.5, 2.0])
def test_dmc_meets_the_targets_with_the_model_gain_off(factor):
    from tether_mpc.io.params import collect_parameters
    from tether_mpc.io.params import config_dir
    from tether_mpc.io.params import load_cast
    folder = config_dir()
    parameters = collect_parameters([folder / 'tank.yaml'], [
        'sim_plant.noise_std=0.002', f'dmc_controller.model_gain={1e-4 * factor}'])
    plan = load_cast(folder / 'casts/tank.yaml')
    runs = compare(plan, parameters, seed=7)
    figures = ensemble_ratios(plan, parameters, seed=7)
    assert figures['true_mse_ratio'] <= 0.5
    assert figures['pulse_rate_tv_ratio'] <= 0.1
    assert runs[DMC].summary['final_model_gain'] == pytest.approx(1e-4, rel=0.02)
    assert runs[PAPER].summary['final_model_gain'] == 1e-4 * factor


def _setpoint_rates(run, plant_settings, depth_per_pulse, max_pulse_rate):
    """Return the pulse rates (Hz) that pay out the cable the setpoint needs, within the limit."""
    import numpy as np
    from tether_mpc.core.plant import initial_cable_out
    cable = np.array([initial_cable_out(plant_settings.replaced(initial_depth=float(depth)))
                      for depth in run.setpoint])
    rates = np.diff(cable) / (depth_per_pulse * np.diff(run.time))
    return np.clip(rates, -max_pulse_rate, max_pulse_rate)


@pytest.mark.parametrize('name', ['calibrated tank test 2'])
def test_the_pulse_rate_target_is_out_of_reach_where_it_is_excused(name):
    # The winch's own cast, open loop: the pulse rate that pays out exactly the cable the
    # setpoint needs at the plant's tether angle, clipped to the limit (on test 2's 62 deg
    # cable the descent and both rises ask for more than 1500 Hz). Any controller that follows
    # the setpoint varies its pulse rate at least that much; it is more than a tenth of the
    # paper's, so the target is out of reach, and dmc comes within 1.2x of it.
    import numpy as np
    from tether_mpc.core.plant import PlantSettings
    from tether_mpc.io.params import collect_parameters
    from tether_mpc.io.params import config_dir
    from tether_mpc.io.params import node_settings
    from tether_mpc.tools.compare import SHIPPED_RUNS
    _, runs = SHIPPED[name]
    params = next(run[2] for run in SHIPPED_RUNS if run[0] == name)
    plant = node_settings(collect_parameters([config_dir() / params]), 'sim_plant')
    settings = plant[PlantSettings]
    rates = _setpoint_rates(runs[DMC], settings, settings.gain, runs[DMC].max_pulse_rate)
    floor = float(np.sum(np.abs(np.diff(rates, prepend=0.0))))
    paper = runs[PAPER].summary['pulse_rate_tv_hz']
    assert floor > 0.1 * paper
    assert runs[DMC].summary['pulse_rate_tv_hz'] < 1.2 * floor


# Noise-free, against the physical limit (tools/yardstick.py), as benchmarks/shipped_runs.py
# prints it: (yardstick, the multiple of it, plus the margin in m^2, dmc must stay within).
# Calibrated test 1 meets issue 14's target (within 1e-6 m^2 of the clairvoyant). The others
# are pinned where they are, with why the target is out of reach:
# - bench deep: 1.06x the clairvoyant (before: 1.32x); a receding horizon of 9.5 s (as far as
#   the setpoint preview reaches) does not plan the 16 s limited descent as one QP over the
#   whole run does.
# - calibrated test 2: the clairvoyant knows the cross-current's tether angle from the start;
#   dmc learns it from the first pulses (with the gain given, 1.10x the clairvoyant).
# - calibrated test 3: the move suppression that keeps the pulse-rate variation within a tenth
#   of the paper's costs it (move_weight 0.005: 1.00x the revealed yardstick, but 0.135 of
#   the paper's variation); the revealed plan itself varies the rate 0.32x as much as paper.
NOISE_FREE_LIMITS = {
    'calibrated tank test 1': ('clairvoyant', 1.0, 1e-6),
    'bench deep (Fig. 12)': ('clairvoyant', 1.07, 0.0),
    'calibrated tank test 2': ('clairvoyant', 2.6, 0.0),
    'calibrated tank test 3': ('revealed', 1.4, 0.0),
}


@pytest.mark.parametrize('name', sorted(NOISE_FREE_LIMITS))
def test_dmc_comes_close_to_the_physical_limit_noise_free(name):
    from tether_mpc.io.params import collect_parameters
    from tether_mpc.io.params import config_dir
    from tether_mpc.io.params import load_cast
    from tether_mpc.tools.compare import SHIPPED_RUNS
    from tether_mpc.tools.yardstick import yardsticks
    _, cast, params, _ = next(run for run in SHIPPED_RUNS if run[0] == name)
    folder = config_dir()
    plan, parameters = load_cast(folder / cast), collect_parameters([folder / params])
    kind, multiple, margin = NOISE_FREE_LIMITS[name]
    bound = yardsticks(plan, parameters)[f'{kind}_mse_m2']
    parameters.setdefault('sim_plant', {})['noise_std'] = 0.0
    ours = simulate(plan, parameters, controller=DMC).summary['true_mse_m2']
    assert ours <= multiple * bound + margin


# The sea casts (issue 15): the shallow cast on the bench winch in a swell.
SEA_CONFIG = Path(__file__).resolve().parents[1] / 'config'


def sea_run(sea, controller=None, sets=(), **options):
    from tether_mpc.io.params import collect_parameters
    from tether_mpc.io.params import load_cast
    return simulate(load_cast(SEA_CONFIG / 'casts' / 'shallow.yaml'),
                    collect_parameters([SEA_CONFIG / 'bench.yaml', SEA_CONFIG / f'sea_{sea}.yaml'],
                                       list(sets)),
                    controller, **options)


@pytest.mark.parametrize('sea, target', [('moderate', 0.1), ('rough', 0.2)])
def test_heave_compensation_holds_the_payload_still_in_a_swell(sea, target):
    paper = sea_run(sea, PAPER)
    compensated = sea_run(sea)
    no_imu = sea_run(sea, sets=['sim_plant.imu_period=0.0'])
    assert compensated.summary['heave_compensation'] is True
    assert not paper.summary['heave_compensation'] and not no_imu.summary['heave_compensation']
    # The holds, against the true depth below the mean surface, in one run: issue 15's ratio.
    assert compensated.summary['hold_rmse_m'] <= target * paper.summary['hold_rmse_m']
    assert compensated.summary['hold_heave_reduction'] >= 0.9
    # Pressure alone sees only part of the heave: it takes out a little of it (reported).
    assert 0.0 < no_imu.summary['hold_heave_reduction'] < 0.5
    heave = compensated.summary['hold_heave_rms_m']
    assert heave == paper.summary['hold_heave_rms_m'] > 0.1
    limit = compensated.max_pulse_rate
    for run in (paper, compensated, no_imu):
        assert run.summary['max_abs_pulse_rate_hz'] <= limit
        # No stall or slack tripped by the heave (a surface-margin hold at the start may come).
        assert not [reason for _, reason in run.safety_holds if 'stall' in reason]
    assert compensated.summary['heave_estimate_rmse_m'] < 0.12 * heave


def test_calm_water_with_the_compensation_on_is_the_bench_run_exactly():
    from tether_mpc.io.params import collect_parameters
    from tether_mpc.io.params import load_cast
    calm = sea_run('calm').summary
    bench = simulate(load_cast(SEA_CONFIG / 'casts' / 'shallow.yaml'),
                     collect_parameters([SEA_CONFIG / 'bench.yaml'])).summary
    assert calm == bench
    assert 'hold_heave_rms_m' not in bench


@pytest.mark.parametrize('controller', [PAPER, DMC])
def test_a_payload_held_fast_in_a_swell_is_still_caught_by_the_stall_detector(controller):
    # Caught on the way down to 5 m and in the 3 m hold; the compensator does not hide it.
    for held in ((4.0, 60.0), (30.0, 60.0)):
        run = sea_run('moderate', controller, held=held)
        stalls = [when for when, reason in run.safety_holds if 'stall' in reason]
        assert stalls and held[0] < stalls[0] < held[0] + 12.0


def test_dmc_tracks_a_short_depth_command_at_the_physical_limit_noise_free():
    # A 0.3 m depth command, its move timed from the motor limits: the preview's rate changes
    # every period, which blocked moves alone cannot represent. dmc optimises deviations from
    # the preview's own rate schedule and meets the clairvoyant (before: 1.0e-4 m^2 over it).
    from tether_mpc.io.params import collect_parameters
    from tether_mpc.tools.yardstick import yardsticks
    plan = {'start_depth': 0.0, 'segments': [{'depth': 0.3, 'hold_time': 2.0}, {'depth': 0.0}]}
    parameters = collect_parameters([], ['sim_plant.noise_std=0'])
    bound = yardsticks(plan, parameters)['clairvoyant_mse_m2']
    ours = simulate(plan, parameters, controller=DMC).summary['true_mse_m2']
    assert ours <= bound + 1e-9
