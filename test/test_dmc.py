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


"""DMC controller and estimator, both modes, against hand-built references (no ROS)."""

import numpy as np
import pytest

from tether_mpc.core import dmc
from tether_mpc.core.gain_estimator import GainSettings
from tether_mpc.core.plant import PlantSettings
from tether_mpc.core.plant import WinchPlant
from tether_mpc.core.settings import DepthEnvelope
from tether_mpc.core.settings import SettingsError
from tether_mpc.core.settings import WinchLimits
from tether_mpc.core.step_response import consecutive_move_times
from tether_mpc.core.step_response import dynamic_matrix
from tether_mpc.core.step_response import StepResponse
from tether_mpc.core.stepper import PulseLimiter
from tether_mpc.core.trajectory import Trajectory
from tether_mpc.core.trajectory import TrajectorySettings
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import node_settings
from tether_mpc.tools.sim import simulate

LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=1e-4)
TANK = ['/**.depth_per_pulse=1.0e-4', 'sim_plant.gain=1.0e-4',
        '/**.max_depth=1.3']


def test_paper_mode_is_unweighted_least_squares_clipped():
    settings = dmc.DmcSettings(mode=dmc.PAPER, prediction_horizon=20, control_horizon=3)
    estimator, controller = dmc.build(settings, LIMITS)
    estimate = estimator.step(0.0, 0.0, settings.control_period)
    reference = np.linspace(0.0005, 0.01, 20)
    a = dynamic_matrix(dmc.model_for(settings, LIMITS), 20, consecutive_move_times(3))
    moves = np.linalg.solve(a.T @ a, a.T @ (reference - estimate.prediction[1:]))
    assert controller.step(estimate, reference) == pytest.approx(moves[0])
    # A large error saturates: the move is clipped to the pulse limit, nothing more.
    assert controller.step(estimate, reference * 100.0) == 1500.0


def test_paper_estimator_takes_the_whole_offset_and_truncates_the_ramp():
    settings = dmc.DmcSettings(mode=dmc.PAPER, prediction_horizon=10, control_horizon=2)
    estimator = dmc.PredictionEstimator(settings, dmc.model_for(settings, LIMITS), 1.0)
    estimate = estimator.step(1.03, 0.0, settings.control_period)
    assert estimate.prediction == pytest.approx(np.full(11, 1.03))
    estimator.predict(100.0)  # one period at 100 Hz: ramps 0.5 mm per period ahead
    p = estimator.estimate().prediction
    assert p[-1] == p[-2]  # truncated: the paper's fake steady state
    with pytest.raises(ValueError, match='one control period'):
        estimator.step(1.03, 0.0, 2.0 * settings.control_period)  # the model is sampled


def test_dmc_estimator_continues_the_ramp_and_filters_noise():
    settings = dmc.DmcSettings(prediction_horizon=10, control_horizon=2)
    estimator = dmc.PredictionEstimator(settings, dmc.model_for(settings, LIMITS), 0.0)
    for _ in range(30):
        estimator.predict(100.0)
    p = estimator.estimate().prediction
    slope = 1e-4 * 100.0 * settings.control_period
    assert np.diff(p) == pytest.approx(np.full(10, slope))
    assert p[0] == pytest.approx(30 * slope)
    before = estimator.estimate().depth
    innovation = estimator.correct(before + 0.004)  # under jump threshold: filtered
    assert 0.0 < estimator.estimate().depth - before < 0.5 * innovation
    estimator.correct(estimator.estimate().depth + 0.05)  # a displacement: taken whole
    assert estimator.estimate().depth == pytest.approx(before + 0.004 * estimator.alpha + 0.05)


def test_alpha_beta_gains_follow_the_tracking_index():
    low = dmc.alpha_beta_gains(0.005, 0.001, 0.05)
    high = dmc.alpha_beta_gains(0.005, 10.0, 0.05)
    assert 0.0 < low[0] < high[0] < 1.0 and 0.0 < low[1] < high[1] < 2.0


def test_unconstrained_step_is_the_precomputed_gain():
    settings = dmc.DmcSettings(prediction_horizon=50, control_horizon=5)
    estimator, controller = dmc.build(settings, LIMITS, 0.0)
    estimate = estimator.estimate()
    reference = np.full(50, 0.001)
    rate = controller.step(estimate, reference)
    moves = controller.unconstrained_moves(reference - estimate.prediction[1:])
    assert rate == pytest.approx(moves[0])
    assert controller.solves['unconstrained'] == 1 and controller.solves['qp'] == 0


def _objective(controller, error, moves):
    hessian, linear, _ = controller.qp_problem(error)
    return 0.5 * moves @ hessian @ moves + linear @ moves


def test_constrained_step_is_optimal_and_inside_the_limits():
    settings = dmc.DmcSettings(prediction_horizon=60, control_horizon=6)
    estimator, controller = dmc.build(settings, LIMITS, 0.0)
    estimate = estimator.estimate()
    reference = np.linspace(0.05, 3.0, 60)  # far more than the limits allow
    rate = controller.step(estimate, reference)
    max_move = LIMITS.max_pulse_accel * settings.control_period
    assert controller.solves['qp'] == 1
    assert abs(rate) <= max_move + 1e-9
    # The QP is over deviations from the preview's rate schedule (here clipped at 1500 Hz):
    # no random feasible plan does better than the solver's.
    import daqp
    rates, response = controller.feedforward(reference, estimate.pulse_rate)
    assert rates == pytest.approx(np.full(60, 1500.0))
    error = reference - estimate.prediction[1:] - response
    nu = settings.control_horizon
    lower, upper = controller.deviation_bounds(rates, estimate.pulse_rate)
    hessian, linear, cumulative = controller.qp_problem(error)
    solution, _, flag, _ = daqp.solve(hessian, linear, cumulative, upper, lower)
    assert flag >= 1 and rates[0] + solution[0] == pytest.approx(rate)
    best = _objective(controller, error, solution)
    rng = np.random.default_rng(3)
    tried = 0
    for _ in range(2000):
        moves = rng.uniform(lower[:nu], upper[:nu])
        if np.all((np.cumsum(moves) >= lower[nu:]) & (np.cumsum(moves) <= upper[nu:])):
            tried += 1
            assert _objective(controller, error, moves) >= best - 1e-12
    assert tried > 100


def test_a_rate_left_outside_lowered_limits_comes_back_inside():
    settings = dmc.DmcSettings(prediction_horizon=40, control_horizon=4)
    lowered = LIMITS.replaced(max_pulse_rate=500.0)
    estimator, controller = dmc.build(settings, lowered, 0.0)
    estimate = dmc.Estimate(estimator.estimate().prediction, 1400.0)
    assert abs(controller.step(estimate, np.full(40, 1.0))) <= 500.0


@pytest.mark.parametrize('mode', [dmc.PAPER, dmc.DMC])
def test_commanded_rate_never_exceeds_the_limits(mode):
    plan = {'segments': [{'depth': 1.2, 'move_time': 3.0, 'hold_time': 2.0},
                         {'depth': 0.0, 'move_time': 3.0}]}
    run = simulate(plan, collect_parameters([], TANK + ['sim_plant.noise_std=0.02']), mode)
    assert np.max(np.abs(run.commanded_rate)) <= 1500.0
    assert np.max(np.abs(run.pulse_rate)) <= 1500.0
    assert run.summary['time_at_limit_s'] > 0.0  # the test does reach the limit
    if mode == dmc.DMC:
        max_move = 6000.0 * 0.05
        changes = np.abs(np.diff(np.concatenate([[0.0], run.commanded_rate])))
        assert np.max(changes) <= max_move + 1e-6


@pytest.mark.parametrize('factor', [0.5, 0.7, 1.4, 2.0])
def test_dmc_holds_without_drift_or_oscillation_under_gain_error(factor):
    plan = {'segments': [{'depth': 0.8, 'move_time': 8.0, 'hold_time': 60.0}]}
    # The winch counts cable at the nominal gain, so the cable-out limit (max_depth) would stop
    # a plant that pays out less per pulse short of the target: raise it as the README says.
    overrides = TANK + [f'sim_plant.gain={1e-4 * factor}', 'stepper_pfm.max_cable_out=2.6']
    run = simulate(plan, collect_parameters([], overrides), dmc.DMC)
    last = run.time > run.time[-1] - 30.0
    error = run.true_depth[last] - 0.8
    assert abs(np.mean(error)) < 0.002          # no offset, no drift
    assert np.max(np.abs(error)) < 0.01         # no sustained oscillation
    first_half, second_half = np.array_split(error, 2)
    assert abs(np.mean(second_half) - np.mean(first_half)) < 0.002
    assert np.std(run.pulse_rate[last]) < 150.0  # the motor is not hunting


def test_raw_noisy_step_response_degrades_paper_tracking():
    # Open-loop test at 500 Hz on the tank plant with 5 mm noise, as the paper recorded it.
    period, horizon = 0.05, 150
    plant = WinchPlant(PlantSettings(gain=1e-4, noise_std=0.005, seed=7), LIMITS, period)
    depth = [plant.measured_depth] + [plant.step(500.0, period) for _ in range(horizon)]
    noisy = StepResponse.from_samples(depth, 500.0, period)
    plan = {'segments': [{'depth': 0.5, 'move_time': 8.0, 'hold_time': 5.0},
                         {'depth': 0.25, 'move_time': 4.0, 'hold_time': 8.0}]}
    parameters = collect_parameters([], TANK)
    smooth = simulate(plan, parameters, dmc.PAPER)
    degraded = simulate(plan, parameters, dmc.PAPER, model=noisy)
    assert degraded.summary['true_mse_m2'] > 2.0 * smooth.summary['true_mse_m2']


def test_paper_mode_falls_behind_on_the_deep_cast_where_the_limit_binds():
    from tether_mpc.io.params import config_dir
    from tether_mpc.io.params import load_cast
    folder = config_dir()
    run = simulate(load_cast(folder / 'casts/deep.yaml'),
                   collect_parameters([folder / 'bench.yaml']), dmc.PAPER)
    at_limit = np.abs(run.pulse_rate) >= 1500.0
    lag = run.setpoint - run.true_depth
    descent = (run.time > 2.0) & (run.time < 16.0)
    assert run.summary['time_at_limit_s'] > 5.0
    assert np.max(lag[descent & at_limit]) > 0.5       # well behind while saturated
    deep_part = descent & (run.setpoint > 6.0)
    assert np.mean(lag[deep_part]) > 0.3                # behind between 6 and 10 m


def test_settings_refuse_bad_values_with_a_clear_message():
    with pytest.raises(SettingsError, match='control_horizon .* must not exceed'):
        dmc.DmcSettings(prediction_horizon=5, control_horizon=6)
    with pytest.raises(SettingsError, match='mode: .* is not one of dmc, paper'):
        dmc.DmcSettings(mode='pid')
    with pytest.raises(SettingsError, match='control_period: 0.0 s is below the minimum'):
        dmc.DmcSettings(control_period=0.0)
    with pytest.raises(SettingsError, match='move_weight: must be finite'):
        dmc.DmcSettings(move_weight=float('nan'))
    with pytest.raises(SettingsError, match='prediction_horizon: expected a whole number'):
        dmc.DmcSettings(prediction_horizon='many')
    with pytest.raises(SettingsError, match='model_lag .* is too long'):
        dmc.DmcSettings(model_lag=5.0, prediction_horizon=20)
    with pytest.raises(ValueError, match='reference must hold 150 setpoints'):
        estimator, controller = dmc.build(dmc.DmcSettings(), LIMITS)
        controller.step(estimator.estimate(), np.zeros(3))


# The run-time parameters of the settings the offline simulator runs (a changed one must be safe
# at any value its range allows). Of the other run-time ones in params.NODE_SETTINGS, the
# supervision and safety timeouts and latches act on messages and the sensor's water figures on
# pressures, neither of which the offline loop has: they are left to the node tests.
SWEPT_SETTINGS = (('trajectory_publisher', TrajectorySettings),
                  ('dmc_controller', dmc.DmcSettings), ('dmc_controller', GainSettings))
RUNTIME_EXTREMES = [(node, name, value)
                    for node, cls in SWEPT_SETTINGS
                    for name, (default, spec) in cls.specs().items() if spec.runtime
                    for value in ((False, True) if isinstance(default, bool)
                                  else (spec.low, spec.high))]
# Short casts that use each setting: auto-timed moves (speed_fraction), holds, displacements
# (jump_sigmas) and a current (disturbance_accel); bench and tank scales.
SWEEP_RUNS = {
    'bench': (['/**.depth_per_pulse=0.5e-3', '/**.max_depth=10.0', 'sim_plant.gain=0.5e-3'],
              {'segments': [{'depth': 3.0, 'hold_time': 3.0},
                            {'depth': 1.5, 'move_time': 6.0, 'hold_time': 4.0},
                            {'depth': 0.0}]}),
    'tank, displacements': (
        TANK + ['sim_plant.displacement_times=[4.0, 13.0]',
                'sim_plant.displacement_offsets=[0.05, 0.05]',
                'sim_plant.displacement_durations=[1.5, 1.5]'],
        {'segments': [{'depth': 0.6, 'hold_time': 3.0},
                      {'depth': 0.3, 'move_time': 4.0, 'hold_time': 6.0},
                      {'depth': 0.0}]}),
    # A 50 degree cable pays out 0.64 m of depth per metre: moves timed for the nominal gain.
    'tank, current': (TANK + ['sim_plant.cable_angle_deg=50.0'],
                      {'segments': [{'depth': 0.5, 'move_time': 8.0, 'hold_time': 4.0},
                                    {'depth': 0.0, 'move_time': 6.0}]}),
}
# A sane run tracks (true-depth RMSE within this factor of the nominal run's, plus the sensor's
# noise) and does not chatter (pulse-rate total variation per second within this factor of
# nominal).
TRACKING_FACTOR = 4.0
CHATTER_FACTOR = 4.0
SENSOR_NOISE = 0.005  # m, sim_plant.noise_std


@pytest.fixture(scope='module')
def nominal_runs():
    return {name: simulate(plan, collect_parameters([], overrides), seed=3)
            for name, (overrides, plan) in SWEEP_RUNS.items()}


def test_the_sweep_covers_every_runtime_setting_the_simulator_reads():
    from tether_mpc.io.params import NODE_SETTINGS
    swept = {cls for _, cls in SWEPT_SETTINGS}
    assert all(cls in NODE_SETTINGS[node] for node, cls in SWEPT_SETTINGS)
    assert len(RUNTIME_EXTREMES) == 2 * sum(
        spec.runtime for cls in swept for _, spec in cls.specs().values())


@pytest.mark.parametrize('run_name', sorted(SWEEP_RUNS))
@pytest.mark.parametrize('node, name, value', RUNTIME_EXTREMES)
def test_every_runtime_setting_is_safe_at_its_extremes(nominal_runs, run_name, node, name,
                                                       value):
    overrides, plan = SWEEP_RUNS[run_name]
    parameters = collect_parameters([], overrides + [f'{node}.{name}={value!r}'])
    run = simulate(plan, parameters, seed=3)
    nominal = nominal_runs[run_name].summary
    summary = run.summary
    assert summary['rmse_m'] <= TRACKING_FACTOR * nominal['rmse_m'] + SENSOR_NOISE
    # Per second: a slower speed_fraction makes a longer run.
    assert (summary['pulse_rate_tv_hz'] / summary['duration_s']
            <= CHATTER_FACTOR * nominal['pulse_rate_tv_hz'] / nominal['duration_s'])
    assert summary['max_abs_pulse_rate_hz'] <= run.max_pulse_rate
    max_depth = node_settings(parameters, 'stepper_pfm')[DepthEnvelope].max_depth
    assert np.all((run.true_depth > -0.05) & (run.true_depth < max_depth))
    # The displacements themselves make most of the nominal run's largest error; a setting may
    # add a quarter of the stepper's overrun latch (overrun_tolerance, 0.2 m by default) to it.
    assert summary['max_abs_error_m'] <= nominal['max_abs_error_m'] + 0.05


@pytest.mark.parametrize('move_weight, error_weight', [(5.0e-4, 10.0), (0.05, 0.1)])
def test_the_weights_are_refused_where_only_their_ratio_would_be_unsafe(move_weight,
                                                                        error_weight):
    with pytest.raises(SettingsError, match='move_weight / error_weight is .* must lie in'):
        dmc.DmcSettings(move_weight=move_weight, error_weight=error_weight)


def test_the_model_scales_exactly_with_the_gain_ratio():
    # Scaling an integrating model by r is the model built with r times the gain.
    settings = dmc.DmcSettings(prediction_horizon=60, control_horizon=6)
    scaled_estimator, scaled = dmc.build(settings, LIMITS, 0.0)
    scaled_estimator.scale_model(1.7)
    scaled.scale_model(1.7)
    exact_estimator, exact = dmc.build(settings.replaced(model_gain=1.7e-4), LIMITS, 0.0)
    for estimator in (scaled_estimator, exact_estimator):
        for rate in (300.0, 600.0, 600.0, 450.0):
            estimator.step(estimator.estimate().depth, rate, settings.control_period)
    assert scaled_estimator.estimate().prediction == pytest.approx(
        exact_estimator.estimate().prediction)
    estimate = exact_estimator.estimate()
    for reference in (np.linspace(0.0, 0.02, 60), np.linspace(0.05, 3.0, 60)):  # free, QP
        assert scaled.step(estimate, reference) == pytest.approx(exact.step(estimate, reference))
    assert scaled.solves == exact.solves


def test_a_cast_the_motor_can_follow_is_followed_without_lag():
    # The move weight damps moves apart from the preview's own: noise-free and with the right
    # model, the tank cast is tracked to well under a millimetre (before: 0.9 mm RMS).
    plan = {'segments': [{'depth': 0.5, 'move_time': 8.0, 'hold_time': 1.0},
                         {'depth': 0.25, 'move_time': 4.0, 'hold_time': 3.0}]}
    run = simulate(plan, collect_parameters([], TANK + ['sim_plant.noise_std=0']), dmc.DMC)
    assert run.summary['true_mse_m2'] < 1e-7
    assert run.summary['max_abs_pulse_rate_hz'] < 1500.0  # the limit did not bind


@pytest.mark.parametrize('factor', [0.5, 2.0])
def test_a_wrong_model_gain_is_learned_in_dmc_mode(factor):
    plan = {'segments': [{'depth': 0.5, 'move_time': 8.0, 'hold_time': 2.0}]}
    # A gain known to be badly identified: the estimate is told so (gain_prior 0.5, not the
    # default 0.25 that keeps a right gain steady through a short cast's first readings).
    overrides = TANK + [f'dmc_controller.model_gain={1e-4 * factor}',
                        'dmc_controller.gain_prior=0.5']
    learned = simulate(plan, collect_parameters([], overrides), dmc.DMC, seed=7)
    fixed = simulate(plan, collect_parameters([], overrides + [
        'dmc_controller.gain_estimation=false']), dmc.DMC, seed=7)
    assert learned.summary['final_model_gain'] == pytest.approx(1e-4, rel=0.03)
    assert fixed.summary['final_model_gain'] == 1e-4 * factor
    assert learned.model_gain[0] == 1e-4 * factor  # identify's value is where it starts
    assert learned.summary['true_mse_m2'] < 0.5 * fixed.summary['true_mse_m2']
    paper = simulate(plan, collect_parameters([], overrides), dmc.PAPER, seed=7)
    assert np.all(paper.model_gain == 1e-4 * factor)  # paper mode learns nothing


def test_the_payout_lag_and_the_dead_time_are_modelled_in_dmc_mode_only():
    settings = dmc.DmcSettings(prediction_horizon=40, model_lag=0.05, model_payout_lag=0.15,
                               model_delay=0.06)
    expected = StepResponse.from_transfer_function(1e-4, 0.05, 40, 0.2, 0.06)
    assert dmc.model_for(settings, LIMITS).coefficients == pytest.approx(expected.coefficients)
    paper = dmc.model_for(settings.replaced(mode=dmc.PAPER), LIMITS)
    published = StepResponse.from_transfer_function(1e-4, 0.05, 40, 0.05)
    assert paper.coefficients == pytest.approx(published.coefficients)
    with pytest.raises(SettingsError, match='model_lag \\+ model_payout_lag \\+ model_delay'):
        dmc.DmcSettings(prediction_horizon=20, model_payout_lag=0.2, model_delay=0.06)


def test_the_reference_is_delayed_by_the_dead_time():
    # A dead time of two periods: the reading k periods ahead should show the setpoint of
    # k - 2 periods ahead; before the preview's first it is extended along its first step.
    settings = dmc.DmcSettings(prediction_horizon=10, control_horizon=3, model_delay=0.1)
    _, controller = dmc.build(settings, LIMITS)
    reference = 0.01 * np.arange(1, 11) ** 2
    shifted = controller.delayed_reference(reference)
    assert shifted[2:] == pytest.approx(reference[:-2])
    assert shifted[:2] == pytest.approx([0.01 - 2 * 0.03, 0.01 - 0.03])
    _, prompt = dmc.build(settings.replaced(model_delay=0.0), LIMITS)
    assert prompt.delayed_reference(reference) == pytest.approx(reference)


def test_modelling_the_lag_and_the_delay_removes_the_lag_behind_the_cast():
    # The calibrated tank's payout lag (0.15 s) and sensor delay (60 ms), noise-free: dmc with
    # both modelled tracks the true depth to a hundredth of the error it makes without
    # (measured: 4.4e-5 -> 3.3e-7 m^2), with less pulse-rate variation; paper mode is the same.
    plan = {'segments': [{'depth': 0.5, 'move_time': 8.0, 'hold_time': 1.0},
                         {'depth': 0.25, 'move_time': 4.0, 'hold_time': 3.0}]}
    plant = TANK + ['sim_plant.noise_std=0', 'sim_plant.lag=0.15', 'sim_plant.sensor_delay=0.06']
    modelled = ['dmc_controller.model_payout_lag=0.15', 'dmc_controller.model_delay=0.06']
    blind = simulate(plan, collect_parameters([], plant), dmc.DMC)
    told = simulate(plan, collect_parameters([], plant + modelled), dmc.DMC)
    assert told.summary['true_mse_m2'] < 0.01 * blind.summary['true_mse_m2']
    assert told.summary['pulse_rate_tv_hz'] < blind.summary['pulse_rate_tv_hz']
    paper = [simulate(plan, collect_parameters([], plant + extra), dmc.PAPER).summary
             for extra in ([], modelled)]
    assert paper[0] == paper[1]


# A 0.3 m depth command on the bench winch, its moves timed from the motor limits (the most
# common operator action): the preview's rate changes every period over the 0.87 s move.
SHORT_MOVE = {'start_depth': 0.0, 'segments': [{'depth': 0.3, 'hold_time': 2.0}, {'depth': 0.0}]}


def test_a_short_move_timed_from_the_limits_is_tracked_exactly_noise_free():
    # The QP optimises deviations from the preview's own rate schedule, so the blocked moves
    # need not represent it (before: true MSE 1.0e-4 m^2, 19 mm behind; paper mode and the
    # clairvoyant yardstick ~1e-23 and ~1e-30).
    run = simulate(SHORT_MOVE, collect_parameters([], ['sim_plant.noise_std=0']), dmc.DMC)
    assert run.summary['true_mse_m2'] < 1e-12
    assert run.summary['max_abs_error_m'] < 1e-6
    changes = np.abs(np.diff(np.concatenate([[0.0], run.commanded_rate])))
    assert np.max(changes) <= 6000.0 * 0.05 + 1e-6  # within the limits, not by luck


def _short_move_mse(mode, overrides=()):
    return np.mean([simulate(SHORT_MOVE, collect_parameters([], list(overrides)), mode,
                             seed=seed).summary['true_mse_m2'] for seed in range(1, 9)])


def test_dmc_is_no_worse_than_paper_on_a_short_move_with_noise():
    # With the model gain given (5 mm noise, seeds 1..8): dmc 3.7e-6 m^2, paper 2.6e-5 (before
    # the schedule: dmc 1.0e-4, 4x worse than paper).
    fixed = ['dmc_controller.gain_estimation=false']
    assert _short_move_mse(dmc.DMC, fixed) < 0.5 * _short_move_mse(dmc.PAPER, fixed)


def test_dmc_is_no_worse_than_paper_on_a_short_move_with_noise_learning_the_gain():
    # With gain_prior 0.5 the estimate swung by a third in the first noisy readings of the
    # move: dmc 3.6e-5 m^2 against paper's 2.6e-5. At the default 0.25: 1.4e-5.
    assert _short_move_mse(dmc.DMC) <= _short_move_mse(dmc.PAPER)


def test_the_schedule_response_is_the_step_response_convolution():
    # The O(N) response (ramp, settled offset, short transient) equals the N x N product, for
    # a lag and a fractional dead time, with the model scaled.
    settings = dmc.DmcSettings(prediction_horizon=60, control_horizon=6, model_lag=0.1,
                               model_delay=0.06)
    _, controller = dmc.build(settings, LIMITS)
    controller.scale_model(1.3)
    reference = 0.2 * np.sin(np.linspace(0.0, 2.0, 60)) ** 2
    rates, response = controller.feedforward(reference, 250.0)
    s = dmc.model_for(settings, LIMITS).extended(60) * 1.3
    product = np.array([np.dot(s[:i + 1][::-1], np.diff(rates, prepend=250.0)[:i + 1])
                        for i in range(60)])
    assert response == pytest.approx(product, abs=1e-12)
    assert np.all(np.abs(rates) <= LIMITS.max_pulse_rate)


def test_a_correction_under_way_is_carried_not_taken_back():
    # The rate runs 200 Hz above the schedule of a preview the last step saw a period earlier:
    # that deviation is carried into the schedule, so only its change is penalised.
    settings = dmc.DmcSettings(prediction_horizon=40, control_horizon=4)
    _, controller = dmc.build(settings, LIMITS)
    times = 0.05 * np.arange(1, 42)
    preview = 0.01 * times ** 2
    first = controller.step(dmc.Estimate(np.zeros(41), 0.0), preview[:40])
    schedule_now = controller._schedule_now
    rates, _ = controller.feedforward(preview[1:], schedule_now + 200.0,
                                      controller._last_step(preview[1:]))
    own_rate = (preview[1] - preview[0]) / 5e-6  # the preview's rate now, Hz
    assert rates[0] == pytest.approx(own_rate + 200.0)
    # A preview it has not seen (a new plan) carries none: its rate now is extrapolated.
    fresh, _ = controller.feedforward(preview[1:], schedule_now + 200.0)
    assert fresh[0] == pytest.approx(own_rate)
    assert first == pytest.approx(preview[0] / 5e-6)  # from rest, the first period's rate


def _jittered_loop(jitter, tell_now):
    """Return the pulse-rate variation of a 5 m move, steps up to ``jitter`` s off, Hz."""
    limits = LIMITS.replaced(depth_per_pulse=5e-4)
    settings = dmc.DmcSettings()
    plan = {'segments': [{'depth': 5.0, 'move_time': 15.0, 'hold_time': 5.0}]}
    trajectory = Trajectory(plan, limits)
    estimator, controller = dmc.build(settings, limits)
    plant = WinchPlant(PlantSettings(gain=5e-4, noise_std=0.0), limits, settings.control_period)
    motor = PulseLimiter(limits)
    rng = np.random.default_rng(3)
    estimate, rates = estimator.estimate(), []
    period, horizon = settings.control_period, settings.prediction_horizon
    for k in range(400):
        # A reading late or early by up to `jitter`: the preview is read at that time.
        now = k * period + rng.uniform(-jitter, jitter)
        command = controller.step(estimate, trajectory.preview(now, period, horizon),
                                  trajectory.setpoint(now) if tell_now else None)
        motor.step(command, period)
        estimate = estimator.step(plant.step(motor.rate, period), motor.rate, period)
        rates.append(motor.rate)
    return float(np.abs(np.diff(rates)).sum())


def test_the_feed_forward_stays_smooth_when_readings_come_late_or_early():
    steady = _jittered_loop(0.0, True)
    # Told the setpoint now, the schedule does not take a late reading's extra setpoint
    # change for a period's worth of speed: the motor works about as hard as on time.
    assert _jittered_loop(0.01, True) < 1.3 * steady
    # From the last step's preview alone it does (what the running node did).
    assert _jittered_loop(0.01, False) > 2.0 * steady
