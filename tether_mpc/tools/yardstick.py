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
The physical limit of a cast as two yardsticks: the least true-depth MSE the winch allows.

Usage::

    python -m tether_mpc.tools.yardstick --cast CAST.yaml [--params PARAMS.yaml]...
        [--set NODE.PARAM=VALUE]... [--detection-periods N] [--json]

Both yardsticks drive the plant ``sim`` would build from the same files (``sim_plant``'s
plant and motor limits, ``dmc_controller.control_period`` as the sample period), noise-free,
with the motor's pulse rate ``u_k`` in each control period as the decision variables
(piecewise constant, as ``sim`` applies it): ``|u_k| <= max_pulse_rate``,
``|u_k - u_{k-1}| <= max_pulse_accel * period`` (``u_{-1} = 0``), cable out
``c_{k+1} = c_k + gain * travel_k`` (the exact discretisation of the first-order ``lag``),
depth ``c_k cos(angle) - offset_k`` at or below the surface and no deeper than the safety
layer's ``max_depth``. Objective: the mean over the samples ``k = 0 .. steps - 1`` of
``(true depth_k - setpoint_k)^2``, on the grid and the way ``sim``'s ``true_mse_m2`` is made,
so the figures compare.

- clairvoyant: one QP over the whole run, every disturbance known in advance. No controller
  on this plant does better (a lower bound; see below for what is relaxed).
- revealed: each disturbance (a displacement's start, its release) becomes known at the
  control period that starts at the first depth sample that shows it (plus ``sensor_delay``
  rounded up to periods; ``--detection-periods 0``: as it happens), and is then assumed to
  persist; the plan is re-optimised then over the rest of the run from the state reached,
  the moves before it fixed. Its figure is the MSE of the
  true trajectory the sequence of plans produces: what a controller that reacts as fast as the
  samples allow, with a perfect plant model, reaches.

Not in the QP (relaxations, so the clairvoyant stays a lower bound): backlash, sensor delay
and resolution (the revealed yardstick's detection delay adds ``sensor_delay``), the safety
layer's surface margin, stall and watchdog stops. Not convex, so handled approximately: the
drum layers' gain and a tether angle that change with cable out (a few fixed-point
iterations: solve, re-linearise along the solution, solve again), and a displacement that
pulls the payload up to the surface (its clamp: the QP lets depth go negative there, which
costs more than the clamp; the reported figures replay the plan through the plant).

The QP is sparse (states kept as variables with the dynamics as equality constraints, so
the KKT system is banded) and solved by Clarabel, an interior-point solver accurate to about
1e-8: see the README, "The physical limit as two yardsticks".
"""

import argparse
from dataclasses import dataclass
import json
import math
import sys
import time as clock

import clarabel
import numpy as np
from scipy import sparse

from .sim import add_run_arguments
from .sim import MAX_STEPS
from .sim import node_configs
from .sim import print_table
from .sim import run_steps
from ..core import dmc
from ..core.plant import PlantSettings
from ..core.plant import WinchPlant
from ..core.settings import DepthEnvelope
from ..core.settings import SettingsError
from ..core.settings import WinchLimits
from ..core.trajectory import CastPlanError
from ..core.trajectory import Trajectory
from ..io.params import collect_parameters
from ..io.params import load_cast

SOLVER = f'clarabel {clarabel.__version__}'
# Internal units of the QP: depth and cable in mm, pulse rates as a share of the limit, so the
# numbers the solver sees are of order 1 .. 1e4 on every cast.
LENGTH_UNIT = 1e-3  # m
# Plant effects the QP leaves out (relaxations); the replay through the plant turns them off.
UNMODELLED = ('noise_std', 'backlash_pulses', 'sensor_delay', 'sensor_resolution')
# Fixed-point iterations for the non-convex drum-layer gain and cable-dependent angle, and
# the change of the plan (Hz) below which they have converged.
MAX_ITERATIONS = 6
CONVERGED_HZ = 1e-3
# Solver statuses taken as solved.
SOLVED = ('Solved',)
MAX_ANGLE_DEG = 80.0  # the plant's clip of the tether angle


class YardstickError(RuntimeError):
    """A QP the solver could not solve."""


@dataclass
class Problem:
    """One cast on one plant, sampled at the control period: what both yardsticks solve."""

    period: float            # s
    time: np.ndarray         # s, the plant's clock at each sample (as it sums its steps)
    setpoint: np.ndarray     # m
    offsets: np.ndarray      # m, the displacements' pull-up at each sample
    events: tuple            # (start s, offset m, duration s) of each displacement
    plant_settings: PlantSettings
    plant_limits: WinchLimits
    max_depth: float         # m, the safety layer's envelope
    cable0: float            # m, cable out at the start
    sensor_delay: float      # s

    @property
    def steps(self):
        """Return the number of samples (control periods) of the run."""
        return self.time.size

    @property
    def nonlinear(self):
        """Return whether the payout per pulse or the tether angle change with cable out."""
        settings = self.plant_settings
        return (getattr(settings, 'drum_core_diameter', 0.0) > 0.0
                or getattr(settings, 'cable_angle_deg_per_m', 0.0) != 0.0)


def build_problem(plan, parameters=None):
    """
    Make the problem of a cast plan on the plant ``sim`` would build from ``parameters``.

    Parameters
    ----------
    plan : dict
        Cast plan (see :class:`tether_mpc.core.trajectory.Trajectory`).
    parameters : dict, optional
        Merged parameters ``{node: {param: value}}``.

    Returns
    -------
    Problem

    """
    trajectory_cfg, controller_cfg, stepper_cfg, plant_cfg = node_configs(parameters)
    period = controller_cfg[dmc.DmcSettings].control_period
    trajectory = Trajectory.from_settings(plan, trajectory_cfg)
    steps = run_steps(trajectory.end_time, period)
    settings = plant_cfg[PlantSettings]
    # The plant's own clock sums its steps: the same float times decide when a displacement
    # shows, so a displacement on a sample boundary falls on the same sample as in sim.
    plant_time = np.empty(steps)
    t = 0.0
    for k in range(steps):
        plant_time[k] = t
        t += period
    events = tuple(zip(settings.displacement_times, settings.displacement_offsets,
                       settings.displacement_durations))
    offsets = np.zeros(steps)
    for start, offset, length in events:
        offsets += np.where((start <= plant_time) & (plant_time < start + length), offset, 0.0)
    cable0 = WinchPlant(settings, plant_cfg[WinchLimits], period).cable_out
    return Problem(period, plant_time, trajectory.setpoint(period * np.arange(steps)), offsets,
                   events, settings, plant_cfg[WinchLimits],
                   stepper_cfg[DepthEnvelope].max_depth, cable0,
                   float(getattr(settings, 'sensor_delay', 0.0)))


def _replay_settings(problem):
    """Return the plant settings with the effects the QP leaves out turned off."""
    specs = PlantSettings.specs()
    return problem.plant_settings.replaced(**{name: 0.0
                                              for name in UNMODELLED if name in specs})


def replay(problem, rates):
    """
    Run pulse rates through the noise-free plant; return ``(true depth, cable out)``, m.

    Parameters
    ----------
    problem : Problem
        The cast on its plant (:func:`build_problem`).
    rates : array_like
        Pulse rate applied in each control period, Hz (positive paying out).

    """
    plant = WinchPlant(_replay_settings(problem), problem.plant_limits, problem.period)
    depth, cable = np.empty(problem.steps), np.empty(problem.steps)
    for k, rate in enumerate(rates):
        depth[k], cable[k] = plant.depth, plant.cable_out
        plant.step(float(rate), problem.period)
    return depth, cable


def true_mse(problem, rates):
    """Return the true-depth MSE of the plant driven at ``rates`` (Hz), m^2, as sim's."""
    depth, _ = replay(problem, rates)
    return float(np.mean((depth - problem.setpoint) ** 2))


def _lag_terms(problem):
    """Return ``(alpha, beta, decay)``: travel = alpha u + beta s, s' = decay s + (1-decay) u."""
    dt, lag = problem.period, problem.plant_settings.lag
    if lag <= 0.0:
        return dt, 0.0, 0.0
    decay = math.exp(-dt / lag)
    return dt - lag * (1.0 - decay), lag * (1.0 - decay), decay


def _lag_states(problem, rates):
    """Return the lagged rate s_k (Hz) the payout follows at each sample, as the plant does."""
    _, _, decay = _lag_terms(problem)
    states = np.zeros(len(rates) + 1)
    for k, rate in enumerate(rates):
        states[k + 1] = rate + (states[k] - rate) * decay
    return states


def _angle_cos(settings, cable):
    angle = np.clip(settings.cable_angle_deg
                    + getattr(settings, 'cable_angle_deg_per_m', 0.0) * cable, 0.0,
                    MAX_ANGLE_DEG)
    return np.cos(np.radians(angle))


def _linearised(problem, cable):
    """
    Return ``(gain, a, b)`` along a cable-out trajectory (m): per-period payout per pulse.

    Depth ``a_k + b_k c_k`` is the tangent of ``c cos(angle(c))`` at the given cable out.
    """
    settings = problem.plant_settings
    gain = np.full(cable.size, settings.gain)
    if getattr(settings, 'drum_core_diameter', 0.0) > 0.0:
        from ..core.drum import Drum
        drum = Drum(settings.drum_core_diameter, settings.drum_cable_diameter,
                    settings.drum_width, settings.cable_length)
        gain = gain * np.array([drum.gain_ratio(c, problem.cable0) for c in cable])
    depth = cable * _angle_cos(settings, cable)
    if getattr(settings, 'cable_angle_deg_per_m', 0.0) == 0.0:
        return gain, np.zeros(cable.size), _angle_cos(settings, cable)
    step = 1e-6
    slope = ((cable + step) * _angle_cos(settings, cable + step)
             - (cable - step) * _angle_cos(settings, cable - step)) / (2.0 * step)
    return gain, depth - slope * cable, slope


def _solve_qp(problem, start, cable_start, lag_start, rate_before, believed, lin,
              state_bounds=True):
    """
    Solve the plan of the periods ``start .. steps - 1`` from the state at sample ``start``.

    Parameters
    ----------
    problem : Problem
        The cast on its plant (:func:`build_problem`).
    start : int
        First sample of the plan; its depth is already fixed.
    cable_start, lag_start, rate_before : float
        Cable out (m), lagged rate (Hz) at sample ``start`` and the rate applied before (Hz).
    believed : numpy.ndarray
        Displacement offsets the plan assumes at samples ``start ..``, m.
    lin : tuple
        ``(gain, a, b)`` over the same samples (see :func:`_linearised`).
    state_bounds : bool
        Keep the depth and cable bounds (a re-plan drops them if they have become infeasible).

    Returns
    -------
    tuple
        ``(rates Hz, solution)``.

    """
    n = problem.steps - start
    limit = problem.plant_limits.max_pulse_rate
    max_change = problem.plant_limits.max_pulse_accel * problem.period / limit
    gain, a, b = (np.asarray(x)[:n] for x in lin)
    alpha, beta, decay = _lag_terms(problem)
    lagged = beta > 0.0
    # Variables: U (rates / limit), C (cable out, mm), E (depth error, mm), then S (lagged
    # rates / limit). The errors as variables make the objective a plain sum of squares whose
    # optimum is small, so the solver's relative gap tolerance is one of the error itself.
    iu, ic, ie, is_ = 0, n, 2 * n, 3 * n
    nvar = (4 if lagged else 3) * n
    scale = limit / LENGTH_UNIT
    target = (a - believed - problem.setpoint[start:]) / LENGTH_UNIT
    hessian = sparse.csc_matrix((np.full(n, 2.0), (ie + np.arange(n), ie + np.arange(n))),
                                shape=(nvar, nvar))
    linear = np.zeros(nvar)

    rows, cols, vals, rhs = [], [], [], []

    def row(entries, value):
        index = len(rhs)
        for col, val in entries:
            rows.append(index)
            cols.append(col)
            vals.append(val)
        rhs.append(value)

    # Equalities: the initial state, the dynamics and the errors.
    row([(ic, 1.0)], cable_start / LENGTH_UNIT)
    for j in range(n):
        row([(ie + j, 1.0), (ic + j, -b[j])], target[j])
    if lagged:
        row([(is_, 1.0)], lag_start / limit)
    for j in range(n - 1):
        travel = [(iu + j, -gain[j] * scale * alpha)]
        if lagged:
            travel.append((is_ + j, -gain[j] * scale * beta))
        row([(ic + j + 1, 1.0), (ic + j, -1.0)] + travel, 0.0)
        if lagged:
            row([(is_ + j + 1, 1.0), (is_ + j, -decay), (iu + j, -(1.0 - decay))], 0.0)
    equalities = len(rhs)
    # Inequalities A x <= b: the motor's rate and acceleration limits.
    before = rate_before / limit
    for j in range(n):
        row([(iu + j, 1.0)], 1.0)
        row([(iu + j, -1.0)], 1.0)
        if j == 0:
            row([(iu, 1.0)], max_change + before)
            row([(iu, -1.0)], max_change - before)
        else:
            row([(iu + j, 1.0), (iu + j - 1, -1.0)], max_change)
            row([(iu + j, -1.0), (iu + j - 1, 1.0)], max_change)
    if state_bounds:
        # Depth at or below the surface, above the envelope's max_depth, and cable out at or
        # above the drum's stop. Where holding still would break a bound (a displacement past
        # the surface, a start below max_depth), the bound gives way to holding still.
        still = a + b * cable_start - believed
        upper = np.maximum(problem.max_depth, still)
        lower = np.minimum(0.0, still)
        # The plant stops cable out at cable_length (when it has one) as at 0.
        top = max(getattr(problem.plant_settings, 'cable_length', math.inf), cable_start)
        for j in range(1, n):
            row([(ic + j, b[j])], (upper[j] - a[j] + believed[j]) / LENGTH_UNIT)
            row([(ic + j, -b[j])], -(lower[j] - a[j] + believed[j]) / LENGTH_UNIT)
            row([(ic + j, -1.0)], 0.0)
            if math.isfinite(top):
                row([(ic + j, 1.0)], top / LENGTH_UNIT)
    constraints = sparse.csc_matrix((vals, (rows, cols)), shape=(len(rhs), nvar))
    cones = [clarabel.ZeroConeT(equalities), clarabel.NonnegativeConeT(len(rhs) - equalities)]
    options = clarabel.DefaultSettings()
    options.verbose = False
    solver = clarabel.DefaultSolver(sparse.triu(hessian).tocsc(), linear, constraints,
                                    np.array(rhs), cones, options)
    solution = solver.solve()
    rates = np.clip(np.asarray(solution.x[iu:iu + n]) * limit, -limit, limit)
    return rates, solution


class _Tally:
    """Solver statistics over the solves of one yardstick."""

    def __init__(self):
        self.solves = 0
        self.iterations = 0
        self.seconds = 0.0
        self.statuses = set()
        self.relaxed = 0
        self.converged = True
        self.objective = math.nan  # the last solve's sum of squared errors, mm^2

    def add(self, solution):
        self.solves += 1
        self.iterations += int(solution.iterations)
        self.seconds += float(solution.solve_time)
        self.statuses.add(str(solution.status).split('.')[-1])
        self.objective = float(solution.obj_val)

    def figures(self, name):
        return {f'{name}_solves': self.solves, f'{name}_iterations': self.iterations,
                f'{name}_solve_time_s': self.seconds,
                f'{name}_status': ', '.join(sorted(self.statuses)),
                f'{name}_relaxed_plans': self.relaxed, f'{name}_converged': self.converged}


def _plan(problem, start, fixed, believed, guess, tally):
    """
    Return the rates of every period: ``fixed`` before ``start``, then the optimised plan.

    The plan is re-linearised along its own replay when the plant is not linear.
    """
    rates = np.concatenate([fixed[:start], guess[start:]])
    iterations = MAX_ITERATIONS if problem.nonlinear else 1
    for iteration in range(iterations):
        _, cable = replay(problem, rates)
        lags = _lag_states(problem, rates)
        lin = tuple(x[start:] for x in _linearised(problem, cable))
        before = rates[start - 1] if start > 0 else 0.0
        plan, solution = _solve_qp(problem, start, cable[start], lags[start], before,
                                   believed[start:], lin)
        if str(solution.status).split('.')[-1] not in SOLVED and start > 0:
            # A re-plan from a state the old belief led to may find a bound unreachable:
            # the motor limits alone are always feasible.
            tally.relaxed += 1
            plan, solution = _solve_qp(problem, start, cable[start], lags[start], before,
                                       believed[start:], lin, state_bounds=False)
        tally.add(solution)
        status = str(solution.status).split('.')[-1]
        if status not in SOLVED:
            raise YardstickError(f'the QP from {problem.time[start]:g} s was not solved: '
                                 f'{status}')
        change = float(np.max(np.abs(plan - rates[start:])))
        rates = np.concatenate([rates[:start], plan])
        if change < CONVERGED_HZ:
            break
        if iteration == iterations - 1 and problem.nonlinear:
            tally.converged = False
    return rates


def clairvoyant(problem):
    """
    Return ``(rates Hz, figures)`` of the best plan with every disturbance known in advance.

    Parameters
    ----------
    problem : Problem
        The cast on its plant (:func:`build_problem`).

    """
    tally = _Tally()
    started = clock.perf_counter()
    zeros = np.zeros(problem.steps)
    rates = _plan(problem, 0, zeros, problem.offsets, zeros, tally)
    # The QP's own optimum: the lower bound proper; the replay equals it on a linear plant
    # whose payload is never pulled up past the surface.
    qp_mse = tally.objective * LENGTH_UNIT ** 2 / problem.steps
    figures = {'clairvoyant_mse_m2': true_mse(problem, rates), 'clairvoyant_qp_mse_m2': qp_mse,
               **tally.figures('clairvoyant'),
               'clairvoyant_wall_time_s': clock.perf_counter() - started}
    return rates, figures


def reveals(problem, detection_periods=1):
    """
    Return when each disturbance becomes known: ``[(sample, event index, 'start'|'release')]``.

    A change shows first in sample ``k``; it happened in period ``k - 1`` (the one that ends
    at sample ``k``). It is known from period ``k - 1 + detection_periods``, plus
    ``sensor_delay`` rounded up to periods.

    Parameters
    ----------
    problem : Problem
        The cast on its plant (:func:`build_problem`).
    detection_periods : int
        Control periods from the one a change happens in to the first plan that knows it:
        1 (the default) is the period that starts at the first sample showing it, as a
        feedback controller can react at the earliest; 0 knows it as it happens.

    """
    delay = detection_periods + sensor_periods(problem)
    found = []
    for index, (start, _, length) in enumerate(problem.events):
        shown = np.flatnonzero((start <= problem.time) & (problem.time < start + length))
        if shown.size == 0:
            continue  # over between two samples: no sample shows it, nothing to react to
        found.append((max(0, int(shown[0]) - 1 + delay), index, 'start'))
        found.append((int(shown[-1]) + delay, index, 'release'))
    return sorted(item for item in found if item[0] < problem.steps)


def sensor_periods(problem):
    """Return the sensor delay in whole control periods, rounded up."""
    return int(math.ceil(problem.sensor_delay / problem.period - 1e-9))


def _belief(problem, known):
    """Return the offsets (m) at every sample assuming each known, unreleased one persists."""
    believed = np.zeros(problem.steps)
    for index, state in known.items():
        if state == 'start':
            believed += problem.events[index][1]
    return believed


def revealed(problem, detection_periods=1, clairvoyant_rates=None):
    """
    Return ``(rates Hz, figures)`` of the plans re-optimised as each disturbance shows.

    Parameters
    ----------
    problem : Problem
        The cast on its plant (:func:`build_problem`).
    detection_periods : int
        See :func:`reveals`.
    clairvoyant_rates : numpy.ndarray, optional
        The clairvoyant plan, reused when there is nothing to reveal.

    """
    tally = _Tally()
    started = clock.perf_counter()
    moments = reveals(problem, detection_periods)
    if not moments and clairvoyant_rates is not None:
        rates = clairvoyant_rates  # nothing shows: the first plan is the clairvoyant one
    else:
        zeros = np.zeros(problem.steps)
        rates = _plan(problem, 0, zeros, zeros, zeros, tally)
        known = {}
        for position, (sample, index, kind) in enumerate(moments):
            known[index] = kind
            if position + 1 < len(moments) and moments[position + 1][0] == sample:
                continue  # several changes known at one period: one re-plan
            rates = _plan(problem, sample, rates, _belief(problem, known), rates, tally)
    figures = {'revealed_mse_m2': true_mse(problem, rates), **tally.figures('revealed'),
               'revealed_wall_time_s': clock.perf_counter() - started,
               'reveal_times_s': [float(problem.period * sample) for sample, _, _ in moments],
               'reveal_kinds': [kind for _, _, kind in moments],
               'detection_periods': detection_periods + sensor_periods(problem)}
    return rates, figures


def yardsticks(plan, parameters=None, detection_periods=1):
    """
    Both yardsticks of a cast plan on the plant ``sim`` would build from ``parameters``.

    Parameters
    ----------
    plan : dict
        Cast plan.
    parameters : dict, optional
        Merged parameters ``{node: {param: value}}`` (the plant's noise is ignored).
    detection_periods : int
        Control periods from the one a disturbance happens in to the re-plan that knows it
        (see :func:`reveals`): 1 reacts at the first sample that shows it, 0 as it happens.

    Returns
    -------
    dict
        ``clairvoyant_mse_m2``, ``revealed_mse_m2`` (m^2), ``reveal_times_s``, ``steps``,
        ``period_s``, ``solver``, and each yardstick's solves, iterations, solve time (s),
        solver status and wall time (s).

    Raises
    ------
    SettingsError, CastPlanError
        For parameters or a plan that ``sim`` refuses.
    YardstickError
        When a QP is not solved.

    """
    if isinstance(detection_periods, bool) or not isinstance(detection_periods, int) \
            or not 0 <= detection_periods <= MAX_STEPS:
        raise SettingsError(f'detection_periods must be a whole number of control periods, '
                            f'0 .. {MAX_STEPS}, got {detection_periods!r}')
    problem = build_problem(plan, parameters)
    rates, figures = clairvoyant(problem)
    _, late = revealed(problem, detection_periods, rates)
    return {**figures, **late, 'steps': problem.steps, 'period_s': problem.period,
            'solver': SOLVER, 'nonlinear_plant': problem.nonlinear}


def _parser():
    parser = argparse.ArgumentParser(
        prog='python -m tether_mpc.tools.yardstick',
        description='The least true-depth MSE the winch allows on a cast: clairvoyant (every '
                    'disturbance known in advance) and revealed (each known once it shows).')
    add_run_arguments(parser)
    parser.add_argument('--detection-periods', type=int, default=1, metavar='N',
                        help='control periods from the one a disturbance happens in to the '
                             're-plan that knows it: 1 (default) reacts at the first sample '
                             'that shows it, 0 as it happens; sensor_delay is added')
    parser.add_argument('--json', action='store_true', help='print the figures as JSON')
    return parser


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        plan = load_cast(args.cast)
        parameters = collect_parameters(args.params, args.set)
        figures = yardsticks(plan, parameters, args.detection_periods)
    except (CastPlanError, SettingsError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except YardstickError as error:
        print(f'error: {error}', file=sys.stderr)
        return 1
    figures['cast'] = args.cast
    if args.json:
        print(json.dumps(figures, sort_keys=True))
    else:
        print_table(figures, sys.stdout)
    return 0


if __name__ == '__main__':
    sys.exit(main())
