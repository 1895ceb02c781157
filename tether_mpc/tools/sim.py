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
"""

import argparse
from dataclasses import dataclass
import json
import math
import sys

import numpy as np

from ..core import dmc
from ..core.cast_state import cast_state
from ..core.metrics import summarize
from ..core.node_settings import PlantNodeSettings
from ..core.plant import PlantSettings
from ..core.plant import WinchPlant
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


def simulate(plan, parameters=None, controller=None, seed=None, duration=None, model=None):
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

    Returns
    -------
    SimulationRun

    """
    parameters = parameters or {}
    check_nodes(parameters)
    trajectory_cfg = node_settings(parameters, 'trajectory_publisher')
    controller_cfg = node_settings(parameters, 'dmc_controller')
    stepper_cfg = node_settings(parameters, 'stepper_pfm')
    stepper_limits = stepper_cfg[WinchLimits]
    plant_cfg = node_settings(parameters, 'sim_plant')
    settings = controller_cfg[dmc.DmcSettings]
    if controller is not None:
        settings = settings.replaced(mode=controller)
    plant_settings = plant_cfg[PlantSettings]
    if seed is not None:
        plant_settings = plant_settings.replaced(seed=seed)

    period = settings.control_period
    horizon = settings.prediction_horizon
    sample_period = plant_cfg[PlantNodeSettings].sample_period
    if abs(sample_period - period) > 1e-9 * period:
        raise SettingsError(
            f'sim_plant.sample_period ({sample_period:g} s) differs from '
            f'dmc_controller.control_period ({period:g} s): the offline simulator reads the '
            'sensor once per control period, so set them equal')
    trajectory = Trajectory.from_settings(plan, trajectory_cfg)
    plant = WinchPlant(plant_settings, plant_cfg[WinchLimits], period)
    # The driver's clock is the run's: its first step ends at the first sample.
    driver = WinchDriver.from_settings(stepper_cfg, start_time=-period)
    # The rate the controller believes the motor runs at, as dmc_controller models it: its
    # own commands through its limits (it does not hear the driver's one-way holds).
    motor_model = PulseLimiter(controller_cfg[WinchLimits])
    # The command travels as a speed: the controller sends it at its depth per pulse, the
    # driver turns it back at its cable per pulse (the drum geometry, when that is set).
    command_gain = controller_cfg[WinchLimits].depth_per_pulse
    geometry_differs = driver.cable_per_pulse != command_gain
    estimator, dmc_controller = dmc.build(settings, controller_cfg[WinchLimits],
                                          plant.measured_depth, model)
    run_time = trajectory.end_time if duration is None else float(duration)
    if not (math.isfinite(run_time) and run_time > 0.0):
        raise SettingsError(f'duration must be a positive number of seconds, got {duration!r}')
    if run_time / period > MAX_STEPS:
        raise SettingsError(f'a run of {run_time:g} s is {run_time / period:.3g} control periods, '
                            f'more than the {MAX_STEPS} simulated at most')
    steps = int(math.ceil(run_time / period - 1e-9))
    if steps < 2:
        raise SettingsError(f'a run of {run_time:g} s is shorter than the two control periods '
                            f'({2 * period:g} s) a run needs')

    time = period * np.arange(steps)
    columns = np.zeros((4, steps))  # measured, true, applied, commanded
    estimate = estimator.estimate()
    restart = False  # the estimator restarts from rest after the motor was held
    holds, safety_holds = (), []
    plan_phase = None
    for k in range(steps):
        now = time[k]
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
                estimate = estimator.reset(plant.measured_depth, motor_model.rate)
                restart = False
            command = dmc_controller.step(estimate, trajectory.preview(now, period, horizon))
        motor_model.step(command, period)
        applied = driver.step(speed_to_pulse_rate(pulse_rate_to_speed(
            command, command_gain), driver.cable_per_pulse) if geometry_differs else command,
            period)
        if driver.holding != holds:
            holds = driver.holding
            safety_holds.append((float(now), ', '.join(holds) or 'ok'))
        columns[:, k] = plant.measured_depth, plant.depth, applied, command
        measured = plant.step(applied, period)
        estimate = estimator.step(measured, motor_model.rate, period)
    measured, true_depth, applied, commanded = columns
    setpoint = trajectory.setpoint(time)
    hold_mask = trajectory.hold_mask(time)
    limit = stepper_limits.max_pulse_rate
    summary = summarize(time, setpoint, measured, applied, limit, true_depth, hold_mask)
    summary.update(controller=settings.mode, seed=plant_settings.seed,
                   control_period_s=period, qp_solves=dmc_controller.solves['qp'],
                   qp_fallbacks=dmc_controller.solves['fallback'])
    return SimulationRun(time, setpoint, measured, true_depth, applied, commanded, hold_mask,
                         limit, summary, tuple(safety_holds))


def _parser():
    parser = argparse.ArgumentParser(
        prog='python -m tether_mpc.tools.sim',
        description='Run a cast plan through the DMC loop offline (no ROS), faster than real '
                    'time, and print its metrics.')
    parser.add_argument('--cast', required=True, help='cast plan YAML file')
    parser.add_argument('--params', action='append', default=[],
                        help='ROS 2 parameter file (config/tether_mpc.yaml format); repeatable')
    parser.add_argument('--controller', choices=(dmc.DMC, dmc.PAPER),
                        help='controller mode (default: dmc_controller.mode)')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                        help='override one parameter, value as YAML; repeatable')
    parser.add_argument('--seed', type=int, help='sensor noise seed (sim_plant.seed)')
    parser.add_argument('--duration', type=float, help='run length, s (default: the plan)')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    parser.add_argument('--plot', metavar='FILE.png', help='write a plot of the run')
    return parser


def _print_table(summary, stream):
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
        _print_table(run.summary, sys.stdout)
    return 0


if __name__ == '__main__':
    sys.exit(main())
