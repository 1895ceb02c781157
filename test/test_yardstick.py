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


"""The two yardsticks of the physical limit: lower bounds, re-plans and the command line."""

import json

import numpy as np
import pytest

from tether_mpc.core.plant import PlantSettings
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import config_dir
from tether_mpc.io.params import load_cast
from tether_mpc.tools import yardstick
from tether_mpc.tools.compare import SHIPPED_RUNS
from tether_mpc.tools.sim import simulate

FOLDER = config_dir()
TANK = FOLDER / 'casts' / 'tank.yaml'
TEST3 = FOLDER / 'tank_displacement.yaml'
NOISE_FREE = {'sim_plant': {'noise_std': 0.0}}
# The shipped runs whose files exist in this tree (others are being added alongside).
EXISTING = [run for run in SHIPPED_RUNS
            if (FOLDER / run[1]).is_file() and (FOLDER / run[2]).is_file()]


def _problem(params='tank.yaml', cast=TANK, **plant):
    parameters = collect_parameters([FOLDER / params])
    parameters.setdefault('sim_plant', {}).update(plant)
    return yardstick.build_problem(load_cast(cast), parameters)


def _merged(params, extra):
    parameters = collect_parameters([FOLDER / params])
    for node, values in extra.items():
        parameters.setdefault(node, {}).update(values)
    return parameters


@pytest.fixture(scope='module')
def test3():
    return yardstick.yardsticks(load_cast(TEST3.parent / 'casts' / 'tank.yaml'),
                                collect_parameters([TEST3]))


def test_a_cast_the_motor_can_follow_exactly_costs_nothing():
    problem = _problem()
    _, figures = yardstick.clairvoyant(problem)
    assert figures['clairvoyant_status'] == 'Solved'
    assert figures['clairvoyant_mse_m2'] < 1e-14
    # Doing nothing is far from it: the figure is of the plan, not a constant.
    assert yardstick.true_mse(problem, np.zeros(problem.steps)) > 1e-2


@pytest.mark.parametrize('run', EXISTING, ids=[run[0] for run in EXISTING])
def test_the_clairvoyant_is_a_lower_bound_of_both_controllers(run):
    name, cast, params, _ = run
    plan = load_cast(FOLDER / cast)
    figures = yardstick.yardsticks(plan, collect_parameters([FOLDER / params]))
    noise_free = _merged(params, NOISE_FREE)
    for mode in ('dmc', 'paper'):
        achieved = simulate(plan, noise_free, controller=mode).summary['true_mse_m2']
        assert figures['clairvoyant_mse_m2'] <= achieved * (1.0 + 1e-6) + 1e-12, mode
    assert figures['revealed_mse_m2'] >= figures['clairvoyant_mse_m2'] * (1.0 - 1e-6) - 1e-12


def test_no_rate_sequence_within_the_motor_limits_beats_the_clairvoyant():
    problem = _problem('tank_displacement.yaml')
    _, figures = yardstick.clairvoyant(problem)
    limits = problem.plant_limits
    rng = np.random.default_rng(3)
    step = limits.max_pulse_accel * problem.period
    for _ in range(5):
        # A random walk inside the rate and acceleration limits, around the clairvoyant plan's
        # neighbourhood of tracking: the setpoint's own rate plus noise.
        wanted = np.gradient(problem.setpoint, problem.period) / problem.plant_settings.gain
        rates, rate = np.empty(problem.steps), 0.0
        for k in range(problem.steps):
            target = wanted[k] + rng.normal(0.0, 100.0)
            rate = np.clip(rate + np.clip(target - rate, -step, step), -limits.max_pulse_rate,
                           limits.max_pulse_rate)
            rates[k] = rate
        assert yardstick.true_mse(problem, rates) >= figures['clairvoyant_mse_m2']


def test_the_qp_optimum_is_the_replayed_plan_on_a_linear_plant():
    problem = _problem('tank_displacement.yaml', lag=0.1)
    rates, figures = yardstick.clairvoyant(problem)
    assert figures['clairvoyant_qp_mse_m2'] == pytest.approx(figures['clairvoyant_mse_m2'],
                                                             rel=1e-6)
    # The plan keeps the motor limits sim's plant enforces.
    limits = problem.plant_limits
    assert np.max(np.abs(rates)) <= limits.max_pulse_rate
    steps = np.abs(np.diff(rates, prepend=0.0))
    assert np.max(steps) <= limits.max_pulse_accel * problem.period * (1.0 + 1e-6)


@pytest.mark.parametrize('lag', [0.0, 0.2])
def test_a_replan_with_the_truth_keeps_the_clairvoyant_plan(lag):
    # The principle of optimality: re-planning from any state the best plan passes through,
    # knowing the same, cannot do better or worse, so the state handed over (cable out, the
    # lagged rate, the rate before) is the plant's.
    problem = _problem('tank_displacement.yaml', lag=lag)
    rates, figures = yardstick.clairvoyant(problem)
    again = yardstick._plan(problem, 150, rates, problem.offsets, np.zeros(problem.steps),
                            yardstick._Tally())
    assert np.array_equal(again[:150], rates[:150])
    assert yardstick.true_mse(problem, again) == pytest.approx(figures['clairvoyant_mse_m2'],
                                                               rel=1e-5)


def test_revealed_is_clairvoyant_without_disturbances():
    figures = yardstick.yardsticks(load_cast(TANK), collect_parameters([FOLDER / 'tank.yaml']))
    assert figures['reveal_times_s'] == []
    assert figures['revealed_mse_m2'] == figures['clairvoyant_mse_m2']
    # A displacement no sample sees (over between two samples) reveals nothing either.
    problem = _problem(displacement_times=[4.21], displacement_offsets=[0.05],
                       displacement_durations=[0.01])
    assert yardstick.reveals(problem) == []


def test_tank_test_3_as_the_issue_quick_check(test3):
    # Issue 14: clairvoyant 1.4e-5 m^2, revealed 9.0e-5 m^2, 7.3e-5 with no detection delay.
    assert test3['clairvoyant_mse_m2'] == pytest.approx(1.4e-5, rel=0.03)
    assert test3['revealed_mse_m2'] == pytest.approx(9.0e-5, rel=0.03)
    assert test3['reveal_times_s'] == pytest.approx([4.25, 5.75, 14.0, 15.5])
    assert test3['reveal_kinds'] == ['start', 'release', 'start', 'release']
    assert test3['steps'] == 560 and test3['period_s'] == 0.05
    at_once = yardstick.revealed(_problem('tank_displacement.yaml'), detection_periods=0)[1]
    assert at_once['revealed_mse_m2'] == pytest.approx(7.3e-5, rel=0.03)
    assert test3['clairvoyant_mse_m2'] < at_once['revealed_mse_m2'] < test3['revealed_mse_m2']


@pytest.mark.skipif('sensor_delay' not in PlantSettings.specs(), reason='no sensor_delay')
def test_the_sensor_delay_delays_the_reveal_and_costs_more(test3):
    problem = _problem('tank_displacement.yaml', sensor_delay=0.04)
    _, late = yardstick.revealed(problem)
    assert late['detection_periods'] == 2
    assert late['reveal_times_s'] == pytest.approx([4.3, 5.8, 14.05, 15.55])
    assert late['revealed_mse_m2'] > test3['revealed_mse_m2']
    # Not in the clairvoyant's QP: the bound stays the same.
    _, early = yardstick.clairvoyant(problem)
    assert early['clairvoyant_mse_m2'] == pytest.approx(test3['clairvoyant_mse_m2'], rel=1e-6)


def test_the_safety_layer_max_depth_binds():
    # The winch driver's envelope (stepper_pfm) keeps the payload above 0.4 m though the
    # cast goes to 0.5 m: the best plan stays above it and cannot follow.
    parameters = collect_parameters([FOLDER / 'tank.yaml'], ['stepper_pfm.max_depth=0.4'])
    problem = yardstick.build_problem(load_cast(TANK), parameters)
    rates, figures = yardstick.clairvoyant(problem)
    depth, _ = yardstick.replay(problem, rates)
    assert np.max(depth) <= 0.4 + 1e-6
    assert figures['clairvoyant_mse_m2'] > 1e-4


@pytest.mark.skipif('cable_angle_deg_per_m' not in PlantSettings.specs(),
                    reason='no cable-dependent angle')
@pytest.mark.parametrize('plant', [
    {'cable_angle_deg': 20.0, 'cable_angle_deg_per_m': 30.0},
    {'drum_core_diameter': 0.05, 'drum_width': 0.02, 'cable_length': 3.0},
])
def test_a_nonlinear_plant_converges_to_its_own_replay(plant):
    problem = _problem('tank_displacement.yaml', **plant)
    assert problem.nonlinear
    _, figures = yardstick.clairvoyant(problem)
    assert figures['clairvoyant_converged']
    assert figures['clairvoyant_solves'] > 1
    # At the fixed point the linearised model is the plant along the plan.
    assert figures['clairvoyant_qp_mse_m2'] == pytest.approx(figures['clairvoyant_mse_m2'],
                                                             rel=1e-3)


def test_the_command_line_prints_json(capsys):
    status = yardstick.main(['--cast', str(TANK), '--params', str(TEST3), '--json'])
    assert status == 0
    figures = json.loads(capsys.readouterr().out)
    for key in ('clairvoyant_mse_m2', 'revealed_mse_m2', 'reveal_times_s', 'steps',
                'period_s', 'solver', 'clairvoyant_solve_time_s', 'clairvoyant_iterations',
                'revealed_solve_time_s', 'revealed_iterations', 'clairvoyant_status'):
        assert key in figures
    assert figures['solver'].startswith('clarabel')
    assert figures['revealed_mse_m2'] > figures['clairvoyant_mse_m2'] > 0.0
    assert yardstick.main(['--cast', str(TANK), '--params', str(TEST3)]) == 0
    assert 'revealed_mse_m2' in capsys.readouterr().out


@pytest.mark.parametrize('argv', [
    ['--cast', 'no/such/cast.yaml'],
    ['--cast', str(TANK), '--params', 'no/such/params.yaml'],
    ['--cast', str(TANK), '--set', 'sim_plant.gain=-1'],
    ['--cast', str(TANK), '--set', 'sim_plant.no_such_parameter=1'],
    ['--cast', str(TANK), '--set', 'nonsense'],
    ['--cast', str(TANK), '--set', 'sim_plant.sample_period=0.1'],
    ['--cast', str(TANK), '--detection-periods', '-1'],
])
def test_the_command_line_refuses_bad_input(argv, capsys):
    assert yardstick.main(argv) == 2
    error = capsys.readouterr().err
    assert error.startswith('error: ') and 'Traceback' not in error


def test_a_failed_solve_is_exit_1(monkeypatch, capsys):
    monkeypatch.setattr(yardstick, 'SOLVED', ('NoSuchStatus',))
    assert yardstick.main(['--cast', str(TANK), '--params', str(TEST3)]) == 1
    assert capsys.readouterr().err.startswith('error: the QP')
