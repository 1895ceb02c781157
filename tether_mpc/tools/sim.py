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
Offline closed-loop simulator: the nodes' core logic in one process, far faster than real time.

Usage::

    python -m tether_mpc.tools.sim --cast CAST.yaml [--params PARAMS.yaml] [--controller paper|dmc]
        [--set NODE.PARAM=VALUE]... [--seed N] [--duration S] [--json] [--plot FILE.png]

Each node's settings come from its own section of the parameter file, as the running stack's
do, so an offline run and an online run of the same files agree. Between the controller and
the plant runs the winch driver ``stepper_pfm`` runs (:class:`~tether_mpc.core.winch.WinchDriver`:
motor limits, command watchdog, safety layer and cable-out count), so the two agree at the
envelope too.

In a swell (``sim_plant.wave_height`` above 0) with a buoy IMU (``sim_plant.imu_period`` above
0), ``dmc`` mode with ``dmc_controller.heave_compensation`` compensates the heave as
``dmc_controller`` does online (:class:`~tether_mpc.core.heave.HeaveCompensator`): the IMU has
run for ``heave_warmup`` before the cast starts, as it does on a buoy that was deployed before
the cast. The summary then also scores the heave a winch holding still would leave
(``hold_heave_rms_m``) and the reduction (``hold_heave_reduction``).
"""

import argparse
from dataclasses import dataclass
import json
import math
import sys

import numpy as np

from ..core import dmc
from ..core.cast_state import cast_state
from ..core.gain_estimator import GainSettings
from ..core.heave import HeaveCompensator
from ..core.heave import HeaveSettings
from ..core.metrics import summarize
from ..core.node_settings import PlantNodeSettings
from ..core.plant import PlantSettings
from ..core.plant import WinchPlant
from ..core.sea import BuoyImu
from ..core.sea import ImuSettings
from ..core.sea import SeaSettings
from ..core.settings import SettingsError
from ..core.settings import shorten
from ..core.settings import WinchLimits
from ..core.stepper import pulse_rate_to_speed
from ..core.stepper import PulseLimiter
from ..core.stepper import speed_to_pulse_rate
from ..core.trajectory import CastPlanError
from ..core.trajectory import Trajectory
from ..core.winch import WinchDriver
from ..io.params import check_nodes
from ..io.params import collect_parameters
from ..io.params import load_cast
from ..io.params import node_settings

# Longest run simulated, control periods (a day at 0.05 s; ~100 MB of signals, minutes to run).
MAX_STEPS = 2_000_000


@dataclass
class SimulationRun:
    """A finished run: the recorded signals and their summary."""

    time: np.ndarray            # s
    setpoint: np.ndarray        # m
    measured_depth: np.ndarray  # m
    true_depth: np.ndarray      # m
    pulse_rate: np.ndarray      # Hz, applied by the motor from each sample to the next
    commanded_rate: np.ndarray  # Hz, as the controller asked
    hold_mask: np.ndarray       # bool
    max_pulse_rate: float       # Hz
    summary: dict
    safety_holds: tuple = ()    # (time s, reason) where the winch driver's holds changed
    model_gain: np.ndarray = None  # m/pulse, the controller's model gain at each sample
    heave: np.ndarray = None    # m, up: the buoy's heave at each sample (in a swell)
    heave_estimate: np.ndarray = None  # m, up: the compensator's estimate (when it runs)


def node_configs(parameters):
    """
    Return the settings of the four nodes an offline run stands for, checked for one.

    Parameters
    ----------
    parameters : dict or None
        Merged parameters ``{node: {param: value}}``.

    Returns
    -------
    tuple of dict
        ``(trajectory_publisher, dmc_controller, stepper_pfm, sim_plant)``: each node's
        settings by class, as :func:`tether_mpc.io.params.node_settings` gives them.

    Raises
    ------
    SettingsError
        For an unknown node or parameter, a bad value, or a sensor that is not read once per
        control period.

    """
    parameters = parameters or {}
    check_nodes(parameters)
    configs = tuple(node_settings(parameters, node) for node in
                    ('trajectory_publisher', 'dmc_controller', 'stepper_pfm', 'sim_plant'))
    period = configs[1][dmc.DmcSettings].control_period
    sample_period = configs[3][PlantNodeSettings].sample_period
    if abs(sample_period - period) > 1e-9 * period:
        raise SettingsError(
            f'sim_plant.sample_period ({sample_period:g} s) differs from '
            f'dmc_controller.control_period ({period:g} s): the offline simulator reads the '
            'sensor once per control period, so set them equal')
    return configs


def run_steps(run_time, period):
    """Return how many control periods (``period`` s) a run of ``run_time`` s has, checked."""
    run_time = float(run_time)
    if not (math.isfinite(run_time) and run_time > 0.0):
        raise SettingsError(f'duration must be a positive number of seconds, got {run_time!r}')
    if run_time / period > MAX_STEPS:
        raise SettingsError(f'a run of {run_time:g} s is {run_time / period:.3g} control periods, '
                            f'more than the {MAX_STEPS} simulated at most')
    steps = int(math.ceil(run_time / period - 1e-9))
    if steps < 2:
        raise SettingsError(f'a run of {run_time:g} s is shorter than the two control periods '
                            f'({2 * period:g} s) a run needs')
    return steps


def simulate(plan, parameters=None, controller=None, seed=None, duration=None, model=None,
             held=None, imu_lead=None):
    """
    Run a cast plan in closed loop.

    Parameters
    ----------
    plan : dict
        Cast plan (see :class:`tether_mpc.core.trajectory.Trajectory`).
    parameters : dict, optional
        Merged parameters ``{node: {param: value}}``
        (:func:`tether_mpc.io.params.collect_parameters`).
    controller : str, optional
        ``'dmc'`` or ``'paper'``; overrides ``dmc_controller.mode``.
    seed : int, optional
        Overrides ``sim_plant.seed``.
    duration : float, optional
        Length of the run, s; by default the plan's length.
    model : StepResponse, optional
        Step-response model for the controller instead of the one its settings describe.
    held : tuple of float, optional
        ``(start, end)``, s: the payload is caught fast over this time (a fault the safety
        layer's stall detector must catch); free throughout by default.
    imu_lead : float, optional
        How long the swell and the buoy IMU run before the cast starts, s (as the running
        stack's from sim_plant's start to the cast's); ``heave_warmup`` by default.

    Returns
    -------
    SimulationRun

    """
    trajectory_cfg, controller_cfg, stepper_cfg, plant_cfg = node_configs(parameters)
    stepper_limits = stepper_cfg[WinchLimits]
    settings = controller_cfg[dmc.DmcSettings]
    if controller is not None:
        settings = settings.replaced(mode=controller)
    plant_settings = plant_cfg[PlantSettings]
    if seed is not None:
        plant_settings = plant_settings.replaced(seed=seed)

    period = settings.control_period
    horizon = settings.prediction_horizon
    trajectory = Trajectory.from_settings(plan, trajectory_cfg)
    plant = WinchPlant(plant_settings, plant_cfg[WinchLimits], period, plant_cfg[SeaSettings])
    heave_cfg = controller_cfg[HeaveSettings]
    imu_cfg = plant_cfg[ImuSettings]
    compensator = imu = None
    if plant.sea is not None and imu_cfg.imu_period > 0.0 and (
            settings.mode == dmc.DMC and heave_cfg.heave_compensation):
        imu = BuoyImu(imu_cfg, plant.sea)
        compensator = HeaveCompensator(heave_cfg, period, horizon)
    if plant.sea is not None:
        # The sea starts with the IMU, imu_lead before the cast, as sim_plant's does.
        lead = heave_cfg.heave_warmup if imu_lead is None else float(imu_lead)
        if not (math.isfinite(lead) and lead >= 0.0):
            raise SettingsError(f'imu_lead must be a non-negative number of seconds, got '
                                f'{imu_lead!r}')
        plant.sea_time_offset = lead
    if compensator is not None:
        imu_time = _warm_up(compensator, imu, imu_cfg.imu_period, lead)
    # The driver's clock is the run's: its first step ends at the first sample.
    driver = WinchDriver.from_settings(stepper_cfg, start_time=-period)
    # The rate the controller believes the motor runs at, as dmc_controller models it: its
    # own commands through its limits (it does not hear the driver's one-way holds).
    motor_model = PulseLimiter(controller_cfg[WinchLimits])
    # The command travels as a speed: the controller sends it at its depth per pulse, the
    # driver turns it back at its cable per pulse (the drum geometry, when that is set).
    command_gain = controller_cfg[WinchLimits].depth_per_pulse
    geometry_differs = driver.cable_per_pulse != command_gain

    def loop_depth(measured):
        # With the compensation the loop controls the cable geometry's depth (see heave).
        return measured if compensator is None else compensator.cable_depth(measured)

    estimator, dmc_controller = dmc.build(settings, controller_cfg[WinchLimits],
                                          loop_depth(plant.measured_depth), model)
    # dmc mode learns the plant's depth per pulse; its model gain is where it starts.
    gain_estimator = dmc.gain_estimator_for(settings, controller_cfg[GainSettings],
                                            controller_cfg[WinchLimits],
                                            loop_depth(plant.measured_depth))
    nominal_gain = dmc.model_gain(settings, controller_cfg[WinchLimits])
    steps = run_steps(trajectory.end_time if duration is None else duration, period)

    time = period * np.arange(steps)
    columns = np.zeros((5, steps))  # measured, true, applied, commanded, model gain
    heave = np.zeros(steps) if plant.sea is not None else None
    heave_estimate = np.zeros(steps) if compensator is not None else None
    estimate = estimator.estimate()
    restart = False  # the estimator restarts from rest after the motor was held
    holds, safety_holds = (), []
    plan_phase = None
    for k in range(steps):
        now = time[k]
        if held is not None:
            plant.held = held[0] <= now < held[1]
        driver.read_depth(plant.measured_depth, now)
        phase = trajectory.phase(now)
        if phase != plan_phase:  # the planner publishes cast_state when it changes
            plan_phase = phase
            driver.follow_plan(cast_state(now, trajectory))
        if driver.stopped:
            # The controller hears winch/safety say stopped: it commands zero and models the
            # motor at rest, as dmc_controller does.
            command = 0.0
            motor_model.stop()
            restart = True
        else:
            if restart:
                estimate = estimator.reset(loop_depth(plant.measured_depth), motor_model.rate)
                if gain_estimator is not None:
                    gain_estimator.reset(loop_depth(plant.measured_depth))
                restart = False
            reference = trajectory.preview(now, period, horizon)
            setpoint_now = trajectory.setpoint(now)
            if compensator is not None:
                reference = compensator.reference(reference)
                setpoint_now = None  # the compensated reference has no "now" of its own
            command = dmc_controller.step(estimate, reference, setpoint_now)
        motor_model.step(command, period)
        applied = driver.step(speed_to_pulse_rate(pulse_rate_to_speed(
            command, command_gain), driver.cable_per_pulse) if geometry_differs else command,
            period)
        if driver.holding != holds:
            holds = driver.holding
            safety_holds.append((float(now), ', '.join(holds) or 'ok'))
        columns[:, k] = (plant.measured_depth, plant.depth, applied, command,
                         nominal_gain * dmc_controller.model_scale)
        if heave is not None:
            heave[k] = plant.heave
        if heave_estimate is not None:
            heave_estimate[k] = compensator.model.heave()
        measured = plant.step(applied, period)
        if compensator is not None:
            imu_time = _read_imu(compensator, imu, imu_time, imu_cfg.imu_period, plant.time,
                                 plant.sea_time_offset)
            measured = compensator.cable_depth(measured, plant.time - imu_time)
        estimate = estimator.step(measured, motor_model.rate, period)
        if gain_estimator is not None:
            # What the safety layer held (either way) says nothing of the gain.
            gain_estimator.step(measured, motor_model.rate, period,
                                frozen=driver.stopped or bool(driver.holding))
            dmc.follow_gain(estimator, dmc_controller, gain_estimator)
    measured, true_depth, applied, commanded, model_gain = columns
    setpoint = trajectory.setpoint(time)
    hold_mask = trajectory.hold_mask(time)
    limit = stepper_limits.max_pulse_rate
    summary = summarize(time, setpoint, measured, applied, limit, true_depth, hold_mask)
    summary.update(controller=settings.mode, seed=plant_settings.seed,
                   control_period_s=period, qp_solves=dmc_controller.solves['qp'],
                   qp_fallbacks=dmc_controller.solves['fallback'],
                   final_model_gain=nominal_gain * dmc_controller.model_scale)
    if heave is not None:
        summary.update(_heave_scores(heave, heave_estimate, hold_mask, summary))
        summary['heave_compensation'] = compensator is not None
    return SimulationRun(time, setpoint, measured, true_depth, applied, commanded, hold_mask,
                         limit, summary, tuple(safety_holds), model_gain, heave, heave_estimate)


def _warm_up(compensator, imu, imu_period, lead):
    """
    Run the IMU into ``compensator`` over the ``lead`` s before the cast.

    Returns the plant time of the last sample, s (0 or a little before: the cast starts then).
    """
    samples = int(math.floor(lead / imu_period + 1e-9))
    when = lead - samples * imu_period  # sea time of the first sample, from 0
    compensator.step(imu.read(when, 0.0), 0.0)
    for _ in range(samples):
        when += imu_period
        compensator.step(imu.read(when, imu_period), imu_period)
    return when - lead


def _read_imu(compensator, imu, imu_time, imu_period, now, offset):
    """Feed the IMU samples due up to plant time ``now`` (s); return the last one's time."""
    while imu_time + imu_period <= now + 1e-9:
        imu_time += imu_period
        compensator.step(imu.read(imu_time + offset, imu_period), imu_period)
    return imu_time


def _heave_scores(heave, heave_estimate, hold_mask, summary):
    """
    Return the scores of a run in a swell (m): what the heave alone leaves in the holds.

    ``hold_heave_rms_m`` is the RMS heave over the holds: a winch holding its cable at the
    setpoint leaves exactly that error below the mean surface. ``hold_heave_reduction`` is one
    less the hold RMS error over it.
    """
    holds = np.asarray(hold_mask, bool)
    rms = float(np.sqrt(np.mean(heave[holds] ** 2))) if holds.any() else 0.0
    scores = {'heave_rms_m': float(np.sqrt(np.mean(heave ** 2))),
              'max_abs_heave_m': float(np.max(np.abs(heave))),
              'hold_heave_rms_m': rms,
              'hold_heave_reduction': 1.0 - summary['hold_rmse_m'] / rms if rms > 0.0 else 0.0}
    if heave_estimate is not None:
        scores['heave_estimate_rmse_m'] = float(np.sqrt(np.mean((heave_estimate - heave) ** 2)))
    return scores


def add_run_arguments(parser):
    """Add the arguments that name an offline run: ``--cast``, ``--params``, ``--set``."""
    parser.add_argument('--cast', required=True, help='cast plan YAML file')
    parser.add_argument('--params', action='append', default=[],
                        help='ROS 2 parameter file (config/tether_mpc.yaml format); repeatable')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                        help='override one parameter, value as YAML; repeatable')


def _parser():
    parser = argparse.ArgumentParser(
        prog='python -m tether_mpc.tools.sim',
        description='Run a cast plan through the DMC loop offline (no ROS), faster than real '
                    'time, and print its metrics.')
    add_run_arguments(parser)
    parser.add_argument('--controller', choices=(dmc.DMC, dmc.PAPER),
                        help='controller mode (default: dmc_controller.mode)')
    parser.add_argument('--seed', type=int, help='sensor noise seed (sim_plant.seed)')
    parser.add_argument('--duration', type=float, help='run length, s (default: the plan)')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    parser.add_argument('--plot', metavar='FILE.png', help='write a plot of the run')
    return parser


def print_table(summary, stream):
    """Print ``summary`` as aligned ``key  value`` lines."""
    width = max(len(key) for key in summary)
    for key, value in summary.items():
        text = f'{value:.6g}' if isinstance(value, float) else str(value)
        print(f'{key:<{width}}  {text}', file=stream)


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        plan = load_cast(args.cast)
        parameters = collect_parameters(args.params, args.set)
        run = simulate(plan, parameters, args.controller, args.seed, args.duration)
    except (CastPlanError, SettingsError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    run.summary['cast'] = args.cast
    if args.plot:
        from .plotting import plot_runs
        try:
            plot_runs([(run.summary['controller'], run)], args.plot, title=args.cast)
        except (OSError, ValueError) as error:  # no such folder, not writable, unknown format
            print(f'error: cannot write the plot {args.plot}: {shorten(error, 120)}',
                  file=sys.stderr)
            return 2
        run.summary['plot'] = args.plot
    if args.json:
        print(json.dumps(run.summary, sort_keys=True))
    else:
        print_table(run.summary, sys.stdout)
    return 0


if __name__ == '__main__':
    sys.exit(main())
