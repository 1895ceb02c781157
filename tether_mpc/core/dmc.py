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
    output and move-suppression weights; the setpoint preview, followed by its own rate
    schedule, the QP optimising deviations from it; and the pulse-rate and pulse-rate-change
    limits as constraints of that QP, solved to optimality each step by DAQP.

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

from .gain_estimator import GainEstimator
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
# The loop takes a new gain estimate when it differs from the one in use by more than this
# fraction: the moves do not follow the estimate's last-digit wander.
GAIN_DEADBAND = 0.005
# m: a preview within this of the last step's shifted by a period continues it (its setpoint
# now and schedule are known, the deviation from it carried on). A heave-compensated preview
# moves by millimetres as the swell forecast updates; a new plan or a stop moves it further.
PREVIEW_TOLERANCE = 0.02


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
    model_payout_lag: float = setting(
        0.0, 's', "First-order lag of the payout behind the pulse rate (the payload's inertia "
        "and drag, the tether's stretch), added to model_lag in dmc mode; paper mode keeps "
        'the published model', low=0.0, high=10.0)
    model_delay: float = setting(
        0.0, 's', 'Dead time of the measured depth behind the pulses in the prediction model: '
        "the sensor's conversion and read-out (dmc mode; paper mode models none). The moves "
        'then aim the true depth, not the late reading, at the setpoint', low=0.0, high=1.0)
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
        0.02, 'm/s^2', 'How fast unmodelled payload speed may change: currents, gain error '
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
        settle = self.model_lag + self.model_payout_lag + self.model_delay
        if settle > 0.25 * self.prediction_horizon * self.control_period:
            raise SettingsError(
                f'model_lag + model_payout_lag + model_delay ({settle:g} s) is too long for a '
                f'{self.prediction_horizon * self.control_period:g} s horizon: lengthen '
                'prediction_horizon so the response settles to its ramp inside it')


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


def model_lag(settings):
    """Return the model's lag, s: ``model_lag``, plus ``model_payout_lag`` in ``dmc`` mode."""
    return settings.model_lag + (settings.model_payout_lag if settings.mode == DMC else 0.0)


def model_delay(settings):
    """Return the model's dead time, s: ``model_delay`` in ``dmc`` mode, none in ``paper``."""
    return settings.model_delay if settings.mode == DMC else 0.0


def model_for(settings, limits):
    """Return the step-response model that ``settings`` describe."""
    return StepResponse.from_transfer_function(
        model_gain(settings, limits), settings.control_period, settings.prediction_horizon,
        model_lag(settings), model_delay(settings))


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
        self._model_step = model.coefficients[:n]
        self._step = self._model_step
        self.model_scale = 1.0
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

    def scale_model(self, ratio):
        """
        Scale the step response by ``ratio``: a new depth-per-pulse estimate over the model's.

        The ramp the held pulse rate adds to the prediction changes with the gain, but the
        correction may already have learned part of that change as an unexplained speed (the
        slope of the prediction's end beyond the model's): the new gain explains that speed
        first, and only the rest of the change moves the prediction.
        """
        step = self._model_step * float(ratio)
        if self._continue_ramp:
            p = self._prediction
            change = (step[-1] - step[-2] - self._step[-1] + self._step[-2]) * self._rate
            unexplained = p[-1] - p[-2] - (self._step[-1] - self._step[-2]) * self._rate
            explained = math.copysign(min(abs(change), abs(unexplained)), change) \
                if change * unexplained > 0.0 else 0.0
            p[1:] += (step - self._step) * self._rate - explained * np.arange(1, p.size)
        self.model_scale = float(ratio)
        self._step = step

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


def _clip(values, limit):
    """Clip ``values`` to ``-limit .. limit`` in place (np.clip is slow on short arrays)."""
    np.minimum(values, limit, out=values)
    np.maximum(values, -limit, out=values)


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
        # The last step's preview (its first is the setpoint now) and its schedule's rate.
        self._last_reference, self._last_schedule, self._schedule_now = None, 0.0, 0.0
        self.model_scale = 1.0
        self.retune(settings)

    def scale_model(self, ratio):
        """
        Scale the model's depth per pulse by ``ratio`` (an online estimate over the model's).

        An integrating model's step response is linear in its gain, so the dynamic matrix
        scales by ``ratio``; with the move weight on speed (gain x rate) the QP's Hessian
        scales by ``ratio^2``, its linear term by ``ratio`` and the unconstrained gain by
        ``1 / ratio``: nothing is rebuilt.
        """
        self.model_scale = float(ratio)

    def retune(self, settings):
        """Take new weights while running; rebuilds the precomputed gain."""
        n, nu = settings.prediction_horizon, settings.control_horizon
        self.settings = settings
        # The reading shows the depth a dead time late: the reading k periods ahead should
        # show the setpoint of k - delay periods ahead (none in paper mode).
        self._reference_at = np.arange(1, n + 1) - model_delay(settings) / settings.control_period
        if settings.mode == PAPER:
            a = dynamic_matrix(self.model, n, consecutive_move_times(nu))
            self._gain = np.linalg.solve(a.T @ a, a.T)
            return
        times = geometric_move_times(n, nu)
        a = dynamic_matrix(self.model, n, times)
        # A blocked move stands for the ramp over the periods since the one before it: the
        # motor may change its rate by one period's worth in each of them.
        self._move_periods = np.diff(times, prepend=-1).astype(float)
        self._move_times = times
        gain = model_gain(settings, self.limits)
        error_weight = settings.error_weight / n
        move_weight = settings.move_weight * gain ** 2
        self._hessian = error_weight * (a.T @ a) + move_weight * np.eye(nu)
        self._weighted_a = error_weight * a.T
        self._gain = np.linalg.solve(self._hessian, self._weighted_a)
        self._cumulative = np.tril(np.ones((nu, nu)))
        # Depth per period of a 1 Hz rate held, m/Hz: turns the preview's speed into rates.
        s = self.model.extended(n)
        self._ramp = s[-1] - s[-2] if self.model.integrating else 0.0
        # The step response is the ramp plus a transient that settles to a constant (lag,
        # dead time): the response to a whole rate schedule is then sums plus a short
        # convolution, O(N) per step instead of the N x N product.
        transient = s - self._ramp * np.arange(1, n + 1)
        self._settled = transient[-1]
        kernel = transient - self._settled
        live = np.flatnonzero(np.abs(kernel) > 1e-12 * max(abs(s[-1]), 1e-300))
        self._transient = kernel[:live[-1] + 1] if live.size else kernel[:0]
        # The rate's lag: the schedule leads the speed it asks for by it (dmc mode's model).
        self._lag_periods = model_lag(settings) / settings.control_period

    def delayed_reference(self, reference):
        """
        Return the setpoints (m) the reading should show 1..N periods ahead, ``dmc`` mode.

        The preview ``reference`` (m, 1..N ahead) itself with no ``model_delay``; else each
        setpoint a dead time later (interpolated; before the preview's first, extended along
        its first step), so that the true depth, not the late reading, meets it.
        """
        reference = np.asarray(reference, dtype=float)
        at = self._reference_at
        if at[0] == 1.0 or reference.size < 2:
            return reference
        shifted = np.interp(at, np.arange(1, reference.size + 1), reference)
        before = at < 1.0
        shifted[before] = reference[0] + (at[before] - 1.0) * (reference[1] - reference[0])
        return shifted

    def feedforward(self, reference, previous, last=None, setpoint_now=None):
        """
        Return the rate schedule that follows the preview, and the model's response to it.

        The preview's own schedule (Hz over each period, within the rate limit) pays out its
        per-period increments at the model's gain, led by the model's lag; a dead time needs
        nothing, since the preview is delayed by it too (:meth:`delayed_reference`). The rate
        now runs apart from that schedule by the deviation the last steps chose, and that
        deviation is carried on: the QP optimises changes of it, so a preview the model can
        follow costs no move whatever the move blocking, and a correction under way is not
        taken back. A settling model (no rate for a speed) holds ``previous``.

        Parameters
        ----------
        reference : array_like
            Setpoint preview, m, 1..N periods ahead (before :meth:`delayed_reference`).
        previous : float
            Rate over the last period, Hz (the estimate's).
        last : tuple of float, optional
            ``(setpoint now, m; the schedule's rate over the last period, Hz)``, as the last
            step's preview gave them; by default (a new preview) the setpoint now is
            extrapolated from the preview (exact inside a cubic move, not across the end of
            one) and no deviation is carried.
        setpoint_now : float, optional
            The setpoint now, m, when the caller knows it: exact whenever the steps come
            (a late or early step shifts the preview by other than a period).

        Returns
        -------
        tuple of numpy.ndarray
            ``(rates, response)``: the schedule with the deviation carried, Hz (N), and the
            depth change it makes over the held rate's free response, m, 1..N periods ahead.

        """
        reference = np.asarray(reference, dtype=float)
        n = reference.size
        if self._ramp <= 0.0 or n < 5:
            return np.full(n, float(previous)), np.zeros(n)
        ramp = self._ramp * self.model_scale
        if setpoint_now is not None:
            now = float(setpoint_now)
        elif last is None:
            now = 4.0 * reference[0] - 6.0 * reference[1] + 4.0 * reference[2] - reference[3]
        else:
            now = last[0]
        # The preview's rates over periods 0 .. N-1.
        schedule = np.empty(n)
        schedule[0] = reference[0] - now
        np.subtract(reference[1:], reference[:-1], out=schedule[1:])
        schedule /= ramp
        if self._lag_periods > 0.0:
            # A first-order lag passes u - tau du/dt: lead the speed by tau times its slope.
            schedule += self._lag_periods * np.gradient(schedule)
        limit = self.limits.max_pulse_rate
        _clip(schedule, limit)
        self._schedule_now = float(schedule[0])
        # A new preview (the first step, a new plan, after a stop) starts with no deviation.
        if last is not None and previous != last[1]:
            schedule += previous - last[1]
            _clip(schedule, limit)
        rates = schedule
        offset = rates - previous
        # Response to the changes: ramp part, settled offset, then the short transient.
        response = np.cumsum(offset)
        response *= ramp
        response += (self._settled * self.model_scale) * offset
        if self._transient.size:
            changes = np.empty(n)
            changes[0] = offset[0]
            np.subtract(rates[1:], rates[:-1], out=changes[1:])
            response += np.convolve(changes, self._transient * self.model_scale)[:n]
        return rates, response

    def _last_step(self, reference):
        """
        Return the setpoint now (m) and the schedule's last rate (Hz), or None.

        Known when the last step's preview was this one's a period earlier (within
        :data:`PREVIEW_TOLERANCE`): a step one period later saw now as its first setpoint.
        """
        last = self._last_reference
        if last is None or last.shape != reference.shape \
                or np.max(np.abs(last[1:] - reference[:-1])) > PREVIEW_TOLERANCE:
            return None
        return float(last[0]), self._last_schedule

    def unconstrained_moves(self, error):
        """Return the optimal moves ignoring the limits, Hz, for a tracking error (m, 1..N)."""
        return (self._gain @ error) / self.model_scale

    def qp_problem(self, error):
        """
        Return the constrained problem for a tracking error (m, 1..N ahead), ``dmc`` mode.

        Returns
        -------
        tuple of numpy.ndarray
            ``(hessian, linear, cumulative)``: minimise ``0.5 x'Hx + linear'x`` over the moves
            ``x`` (Hz), with ``cumulative @ x`` the rate changes they add up to.

        """
        scale = self.model_scale
        linear = -(self._weighted_a @ error) * scale
        return self._hessian * scale ** 2, linear, self._cumulative

    def deviation_bounds(self, rates, previous):
        """
        Return the bounds of the QP over deviations from the rate schedule ``rates`` (Hz).

        Returns
        -------
        tuple of numpy.ndarray
            ``(lower, upper)`` on ``[x; cumulative @ x]``: the total rate's change over each
            blocked move's periods within the pulse-rate-change limit, and the total rate at
            each move time within the pulse-rate limit.

        """
        limit = self.limits.max_pulse_rate
        max_move = self.limits.max_pulse_accel * self.settings.control_period
        nu = self._move_times.size
        at_moves = rates[self._move_times]
        lower, upper = np.empty(2 * nu), np.empty(2 * nu)
        # Change of the total rate over each move's periods: the schedule's plus the move.
        changes = upper[:nu]
        changes[0] = at_moves[0] - previous
        np.subtract(at_moves[1:], at_moves[:-1], out=changes[1:])
        np.subtract(-max_move * self._move_periods, changes, out=lower[:nu])
        np.subtract(max_move * self._move_periods, changes, out=upper[:nu])
        # A rate left outside the limits (limits lowered at run time) must stay feasible:
        # the first move may then exceed the change limit to get back inside.
        lower[0] = min(lower[0], limit - at_moves[0])
        upper[0] = max(upper[0], -limit - at_moves[0])
        np.subtract(-limit, at_moves, out=lower[nu:])
        np.subtract(limit, at_moves, out=upper[nu:])
        return lower, upper

    def step(self, estimate, reference, setpoint_now=None):
        """
        Return the pulse rate to command now (it decides; it advances nothing in time).

        In ``dmc`` mode it keeps the preview, so that the next step, a period later, knows
        the setpoint now and the deviation from the preview's schedule (:meth:`feedforward`).

        Parameters
        ----------
        estimate : Estimate
            From :meth:`PredictionEstimator.step`.
        reference : array_like
            Setpoints 1 .. N periods ahead, m (N = prediction horizon).
        setpoint_now : float, optional
            The setpoint now, m (``dmc`` mode's feed-forward; by default taken from the last
            step's preview, which is exact only when the steps come a period apart).

        Returns
        -------
        float
            Pulse rate, Hz, positive paying out (down); within the limits.

        """
        reference = np.asarray(reference, dtype=float)
        n = self.settings.prediction_horizon
        if reference.shape != (n,):
            raise ValueError(f'reference must hold {n} setpoints, got shape {reference.shape}')
        previous = estimate.pulse_rate
        limit = self.limits.max_pulse_rate
        if self.settings.mode == PAPER:
            moves = self.unconstrained_moves(reference - estimate.prediction[1:])
            return float(np.clip(previous + moves[0], -limit, limit))
        rates, response = self.feedforward(reference, previous, self._last_step(reference),
                                           setpoint_now)
        self._last_reference, self._last_schedule = reference, self._schedule_now
        error = self.delayed_reference(reference) - estimate.prediction[1:] - response
        moves = self.unconstrained_moves(error)
        lower, upper = self.deviation_bounds(rates, previous)
        values = np.concatenate([moves, np.cumsum(moves)])
        if np.all(values >= lower) and np.all(values <= upper):
            self.solves['unconstrained'] += 1
            return float(rates[0] + moves[0])
        hessian, linear, cumulative = self.qp_problem(error)
        solution, exitflag = _solve_qp(hessian, linear, cumulative, upper, lower)
        if exitflag >= 1:
            self.solves['qp'] += 1
            rate = rates[0] + solution[0]
        else:
            self.solves['fallback'] += 1
            rate = rates[0] + np.clip(moves[0], lower[0], upper[0])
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


def gain_estimator_for(settings, gain_settings, limits, initial_depth=0.0):
    """
    Make the online gain estimator of a ``dmc`` loop; None in ``paper`` mode.

    It starts from the model's depth per pulse (:func:`model_gain`) and runs even while
    ``gain_estimation`` is off (it is then frozen), so that switching it on at run time works.
    """
    if settings.mode != DMC:
        return None
    return GainEstimator.from_settings(gain_settings, model_gain(settings, limits), settings,
                                       initial_depth)


def follow_gain(estimator, controller, gain_estimator):
    """
    Scale the loop's model to the gain estimate if it moved past :data:`GAIN_DEADBAND`.

    With ``gain_estimation`` off the model goes back to its own gain.

    Returns
    -------
    bool
        True if the model was rescaled.

    """
    ratio = gain_estimator.ratio if gain_estimator.settings.gain_estimation else 1.0
    if abs(ratio - controller.model_scale) <= GAIN_DEADBAND * controller.model_scale:
        return False
    estimator.scale_model(ratio)
    controller.scale_model(ratio)
    return True
