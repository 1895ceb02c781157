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
Dynamic Matrix Control of the winch, in two modes behind one interface.

``paper``
    The paper's Algorithm 1 as published: the free-response prediction is corrected by the
    whole measured offset, the moves are the unweighted least squares
    ``du = (A^T A)^-1 A^T E``, the result is clipped to the pulse limit, and the prediction is
    truncated at N (its last value is held on each shift). Kept as the baseline.

``dmc`` (default)
    The same step-response model and dynamic matrix, with: a prediction that continues the
    integrating ramp past N; an alpha-beta correction of depth and of an unmeasured speed
    disturbance (offset-free under currents and gain error, and it filters sensor noise);
    output and move-suppression weights; the setpoint preview; and the pulse-rate and
    pulse-rate-change limits as constraints of a QP solved to optimality each step by DAQP.

A closed loop reads::

    estimate = estimator.step(measured_depth, applied_pulse_rate, period)
    pulse_rate = controller.step(estimate, trajectory.preview(t, period, horizon))
    measured_depth = plant.step(driver.step(pulse_rate, period), period)

Every block that advances in time does so in ``step(input..., dt)``, ``dt`` the time passed in
seconds; the controller's ``step`` decides the command now and advances nothing. Run-time
changes of settings go through ``retune``.
"""

from dataclasses import dataclass
import math

import numpy as np

from .settings import setting
from .settings import Settings
from .settings import SettingsError
from .step_response import consecutive_move_times
from .step_response import dynamic_matrix
from .step_response import geometric_move_times
from .step_response import StepResponse

PAPER = 'paper'
DMC = 'dmc'
# Only the ratio of the two weights shapes the moves; outside this range the offline sweep
# (test_dmc.py) sees chatter (below) or a lagging winch (above).
MOVE_WEIGHT_RATIO = (5.0e-4, 0.05)


@dataclass(frozen=True)
class DmcSettings(Settings):
    """Tuning of the DMC controller and its estimator."""

    mode: str = setting(DMC, '', 'Controller: dmc (ours) or paper (the published baseline)',
                        choices=(DMC, PAPER))
    control_period: float = setting(0.05, 's', 'Control period', low=0.001, high=1.0)
    prediction_horizon: int = setting(
        150, 'samples', 'Prediction horizon N (also the step-response length)', low=2,
        high=5000)
    control_horizon: int = setting(15, 'moves', 'Control horizon nu (future moves optimised)',
                                   low=1, high=50)
    model_gain: float = setting(
        0.0, 'm/pulse', 'Depth per pulse of the prediction model; 0 uses depth_per_pulse',
        low=0.0, high=0.1)
    model_lag: float = setting(0.0, 's', 'First-order lag of the prediction model', low=0.0,
                               high=10.0)
    error_weight: float = setting(
        1.0, '1/m^2', 'Weight on the mean squared tracking error over the horizon (dmc mode)',
        low=0.1, high=10.0, runtime=True)
    move_weight: float = setting(
        0.005, 's^2/m^2', 'Weight on squared changes of commanded speed (move suppression, '
        'dmc mode); move_weight / error_weight must lie in 5e-4 .. 0.05', low=5.0e-4,
        high=0.05, runtime=True)
    noise_std: float = setting(
        0.005, 'm', 'Expected depth measurement noise (sets the estimator gains, dmc mode)',
        low=1.0e-6, high=0.05, runtime=True)
    disturbance_accel: float = setting(
        0.05, 'm/s^2', 'How fast unmodelled payload speed may change: currents, gain error '
        '(sets the estimator gains, dmc mode)', low=1.0e-6, high=0.5, runtime=True)
    jump_sigmas: float = setting(
        4.0, 'noise std', 'An innovation larger than this many noise_std is taken whole as a '
        'sudden displacement instead of being filtered; 0 turns it off (dmc mode)', low=0.0,
        high=100.0, runtime=True)

    def check(self):
        ratio = self.move_weight / self.error_weight
        low, high = MOVE_WEIGHT_RATIO
        if not low * (1.0 - 1e-9) <= ratio <= high * (1.0 + 1e-9):  # the ends, free of rounding
            raise SettingsError(
                f'move_weight / error_weight is {ratio:.3g}; it must lie in {low:g} .. '
                f'{high:g} (below, the moves chatter; above, the winch lags the setpoint)')
        if self.control_horizon > self.prediction_horizon:
            raise SettingsError(
                f'control_horizon ({self.control_horizon}) must not exceed prediction_horizon '
                f'({self.prediction_horizon})')
        if self.model_lag > 0.25 * self.prediction_horizon * self.control_period:
            raise SettingsError(
                f'model_lag {self.model_lag} s is too long for a '
                f'{self.prediction_horizon * self.control_period:g} s horizon: lengthen '
                'prediction_horizon so the lag settles inside it')


def alpha_beta_gains(noise_std, accel_std, period):
    """
    Steady-state gains of the alpha-beta (constant-velocity Kalman) filter.

    Kalata's closed form for the tracking index ``lambda = accel_std period^2 / noise_std``.

    Returns
    -------
    tuple of float
        ``(alpha, beta)``: depth and per-sample speed correction per unit innovation.

    """
    tracking = accel_std * period ** 2 / noise_std
    r = (4.0 + tracking - math.sqrt(8.0 * tracking + tracking ** 2)) / 4.0
    alpha = 1.0 - r ** 2
    beta = 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(1.0 - alpha)
    return alpha, beta


@dataclass(frozen=True)
class Estimate:
    """The estimator's output: the free response and the pulse rate it assumes is held."""

    prediction: np.ndarray  # depth now and 1..N periods ahead with the rate held, m (N + 1)
    pulse_rate: float       # rate applied over the last period, Hz

    @property
    def depth(self):
        """Estimated depth now, m."""
        return float(self.prediction[0])


def model_gain(settings, limits):
    """Return the model's depth per pulse, m: ``model_gain``, or ``depth_per_pulse`` if 0."""
    return settings.model_gain or limits.depth_per_pulse


def model_for(settings, limits):
    """Return the step-response model that ``settings`` describe."""
    return StepResponse.from_transfer_function(
        model_gain(settings, limits), settings.control_period, settings.prediction_horizon,
        settings.model_lag)


class PredictionEstimator:
    """
    DMC free-response prediction, corrected by each depth measurement.

    Parameters
    ----------
    settings : DmcSettings
        Mode, horizon and estimator tuning.
    model : StepResponse
        Step-response model; its length must be at least the prediction horizon.
    initial_depth : float
        Depth at the start, m.

    """

    def __init__(self, settings, model, initial_depth=0.0):
        if len(model) < settings.prediction_horizon:
            raise ValueError(f'step response has {len(model)} samples; the prediction horizon '
                             f'needs {settings.prediction_horizon}')
        self.settings = settings
        self.model = model
        n = settings.prediction_horizon
        self._step = model.coefficients[:n]
        # The paper truncates the ramp at N; ours continues it when the plant integrates.
        self._continue_ramp = settings.mode == DMC and model.integrating
        self.retune(settings)
        self.reset(initial_depth)

    def retune(self, settings):
        """Take new estimator tuning (noise and disturbance figures) while running."""
        if settings.mode == PAPER:
            self.alpha, self.beta = 1.0, 0.0
        else:
            self.alpha, self.beta = alpha_beta_gains(
                settings.noise_std, settings.disturbance_accel, settings.control_period)
            if not self.model.integrating:
                self.beta = 0.0
        self.settings = settings
        self._correction = self.alpha + self.beta * np.arange(settings.prediction_horizon + 1)
        self._jump = (settings.jump_sigmas * settings.noise_std
                      if settings.mode == DMC and settings.jump_sigmas > 0.0 else math.inf)

    def reset(self, depth, pulse_rate=0.0):
        """Start again at rest (or at ``pulse_rate``) at ``depth``; return the estimate."""
        self._prediction = np.full(self.settings.prediction_horizon + 1, float(depth))
        if pulse_rate:
            self._prediction[1:] += self._step * pulse_rate
        self._rate = float(pulse_rate)
        return self.estimate()

    def estimate(self):
        """Return the current estimate, without a new measurement."""
        return Estimate(self._prediction.copy(), self._rate)

    def predict(self, applied_rate):
        """Advance one period with ``applied_rate`` (Hz) held over it; no measurement."""
        p = self._prediction
        p[1:] += self._step * (applied_rate - self._rate)
        self._rate = float(applied_rate)
        p[:-1] = p[1:]
        p[-1] = 2.0 * p[-2] - p[-3] if self._continue_ramp else p[-2]

    def correct(self, measured_depth):
        """Correct the prediction with a depth measurement (m); return the innovation."""
        innovation = float(measured_depth) - self._prediction[0]
        if abs(innovation) > self._jump:
            # Far outside the noise: the payload was displaced; move the whole prediction.
            self._prediction += innovation
        else:
            self._prediction += self._correction * innovation
        return innovation

    def step(self, measured_depth, applied_rate, dt):
        """
        Advance one period and correct with the depth measured at its end.

        Parameters
        ----------
        measured_depth : float
            Depth measured now, m (positive down).
        applied_rate : float
            Pulse rate the winch ran at over the period just ended, Hz (positive paying out).
        dt : float
            Time passed, s: the control period (the model is sampled at it).

        Returns
        -------
        Estimate

        Raises
        ------
        ValueError
            If ``dt`` is not the control period.

        """
        period = self.settings.control_period
        if not abs(dt - period) <= 1e-6 * period:
            raise ValueError(f'the estimator steps one control period ({period:g} s), not '
                             f'{dt!r} s')
        self.predict(applied_rate)
        self.correct(measured_depth)
        return self.estimate()


def _solve_qp(hessian, linear, constraint_matrix, upper, lower):
    """Solve ``min 0.5 x'Hx + f'x`` s.t. ``lower <= [x; Cx] <= upper`` with DAQP."""
    import daqp  # imported here so the unconstrained and paper paths need no solver
    x, _, exitflag, _ = daqp.solve(hessian, linear, constraint_matrix, upper, lower)
    return np.asarray(x), exitflag


class DmcController:
    """
    DMC moves from an estimate and a setpoint preview.

    Parameters
    ----------
    settings : DmcSettings
        Mode, horizons and weights.
    limits : WinchLimits
        Pulse-rate and pulse-rate-change limits.
    model : StepResponse
        Step-response model (the same one the estimator uses).

    """

    def __init__(self, settings, limits, model):
        self.limits = limits
        self.model = model
        self.solves = {'unconstrained': 0, 'qp': 0, 'fallback': 0}
        self.retune(settings)

    def retune(self, settings):
        """Take new weights while running; rebuilds the precomputed gain."""
        n, nu = settings.prediction_horizon, settings.control_horizon
        self.settings = settings
        if settings.mode == PAPER:
            a = dynamic_matrix(self.model, n, consecutive_move_times(nu))
            self._gain = np.linalg.solve(a.T @ a, a.T)
            return
        a = dynamic_matrix(self.model, n, geometric_move_times(n, nu))
        gain = model_gain(settings, self.limits)
        error_weight = settings.error_weight / n
        self._hessian = error_weight * (a.T @ a) + settings.move_weight * gain ** 2 * np.eye(nu)
        self._weighted_a = error_weight * a.T
        self._gain = np.linalg.solve(self._hessian, self._weighted_a)
        self._cumulative = np.tril(np.ones((nu, nu)))

    def unconstrained_moves(self, error):
        """Return the optimal moves ignoring the limits, Hz, for a tracking error (m, 1..N)."""
        return self._gain @ error

    def qp_problem(self, error):
        """
        Return the constrained problem for a tracking error (m, 1..N ahead), ``dmc`` mode.

        Returns
        -------
        tuple of numpy.ndarray
            ``(hessian, linear, cumulative)``: minimise ``0.5 x'Hx + linear'x`` over the moves
            ``x`` (Hz), with ``cumulative @ x`` the rate changes they add up to.

        """
        return self._hessian, -(self._weighted_a @ error), self._cumulative

    def step(self, estimate, reference):
        """
        Return the pulse rate to command now (it decides; it advances nothing in time).

        Parameters
        ----------
        estimate : Estimate
            From :meth:`PredictionEstimator.step`.
        reference : array_like
            Setpoints 1 .. N periods ahead, m (N = prediction horizon).

        Returns
        -------
        float
            Pulse rate, Hz, positive paying out (down); within the limits.

        """
        reference = np.asarray(reference, dtype=float)
        n = self.settings.prediction_horizon
        if reference.shape != (n,):
            raise ValueError(f'reference must hold {n} setpoints, got shape {reference.shape}')
        error = reference - estimate.prediction[1:]
        moves = self.unconstrained_moves(error)
        previous = estimate.pulse_rate
        limit = self.limits.max_pulse_rate
        if self.settings.mode == PAPER:
            return float(np.clip(previous + moves[0], -limit, limit))
        max_move = self.limits.max_pulse_accel * self.settings.control_period
        rates = previous + np.cumsum(moves)
        if np.all(np.abs(moves) <= max_move) and np.all(np.abs(rates) <= limit):
            self.solves['unconstrained'] += 1
            return float(rates[0])
        nu = moves.size
        move_upper = np.full(nu, max_move)
        move_lower = -move_upper
        rate_upper, rate_lower = limit - previous, -limit - previous
        # A rate left outside the limits (limits lowered at run time) must stay feasible:
        # the first move may then exceed the change limit to get back inside.
        move_lower[0] = min(move_lower[0], rate_upper)
        move_upper[0] = max(move_upper[0], rate_lower)
        upper = np.concatenate([move_upper, np.full(nu, rate_upper)])
        lower = np.concatenate([move_lower, np.full(nu, rate_lower)])
        hessian, linear, cumulative = self.qp_problem(error)
        solution, exitflag = _solve_qp(hessian, linear, cumulative, upper, lower)
        if exitflag >= 1:
            self.solves['qp'] += 1
            rate = previous + solution[0]
        else:
            self.solves['fallback'] += 1
            rate = previous + np.clip(moves[0], move_lower[0], move_upper[0])
        return float(np.clip(rate, -limit, limit))


def build(settings, limits, initial_depth=0.0, model=None):
    """
    Make the estimator and controller of one DMC loop.

    Parameters
    ----------
    settings : DmcSettings
        Mode, horizons, weights and estimator tuning.
    limits : WinchLimits
        Pulse-rate limits and the nominal depth per pulse.
    initial_depth : float, optional
        Depth at the start, m.
    model : StepResponse, optional
        Step-response model; by default the one ``settings`` describe.

    Returns
    -------
    tuple
        ``(PredictionEstimator, DmcController)``

    """
    model = model if model is not None else model_for(settings, limits)
    return (PredictionEstimator(settings, model, initial_depth),
            DmcController(settings, limits, model))
