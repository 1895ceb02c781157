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
Step-response models for DMC: depth (m) after a unit step of pulse rate (1 Hz).

The winch is an integrating plant: its step response is a ramp that never settles. A DMC
that truncates it at the horizon length treats the end of the ramp as a steady state; here an
integrating model instead continues the ramp at its final slope (:meth:`StepResponse.extended`).
"""

import math

import numpy as np


class StepResponse:
    """
    Sampled unit-step response ``S[k]`` = depth at ``k + 1`` periods after a 1 Hz step.

    Parameters
    ----------
    coefficients : array_like
        ``S_1 .. S_N`` in m/Hz; at least 2 values, all finite.
    period : float
        Sample (control) period, s.
    integrating : bool
        True if the plant integrates (the response keeps rising at its final slope past N);
        False if it settles (the response stays at ``S_N``).

    """

    def __init__(self, coefficients, period, integrating=True):
        values = np.asarray(coefficients, dtype=float).ravel()
        if values.size < 2:
            raise ValueError('a step response needs at least 2 samples')
        if not np.all(np.isfinite(values)):
            raise ValueError('step response samples must be finite')
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0.0):
            raise ValueError(f'period must be a positive number of seconds, got {period!r}')
        self.coefficients = values
        self.coefficients.setflags(write=False)
        self.period = float(period)
        self.integrating = bool(integrating)

    def __len__(self):
        return self.coefficients.size

    @classmethod
    def from_transfer_function(cls, gain, period, length, lag=0.0, delay=0.0):
        """
        Step response of ``gain exp(-delay s) / (s (lag s + 1))`` (pulse rate Hz to depth m).

        Parameters
        ----------
        gain : float
            Depth per pulse, m (paper Eq. 15: 0.5e-3; Eq. 16: 0.1e-3); must be positive.
        period : float
            Sample period, s.
        length : int
            Number of samples N.
        lag : float, optional
            First-order time constant of the motor/drum, s (0 for none).
        delay : float, optional
            Dead time of the measured depth behind the pulses, s (0 for none): the sensor's
            conversion and read-out.

        """
        if not (math.isfinite(gain) and gain > 0.0):
            raise ValueError(f'gain must be a positive number of m per pulse, got {gain!r}')
        if not (math.isfinite(lag) and lag >= 0.0):
            raise ValueError(f'lag must be a non-negative number of seconds, got {lag!r}')
        if not (math.isfinite(delay) and delay >= 0.0):
            raise ValueError(f'delay must be a non-negative number of seconds, got {delay!r}')
        if int(length) != length or length < 2:
            raise ValueError(f'length must be a whole number >= 2, got {length!r}')
        # The delayed response is the undelayed one shifted: zero until the delay has passed.
        t = np.maximum(period * np.arange(1, int(length) + 1) - delay, 0.0)
        if lag > 0.0:
            # A step is constant between samples, so sampling the continuous response is exact.
            values = gain * (t - lag * -np.expm1(-t / lag))
        else:
            values = gain * t
        return cls(values, period, integrating=True)

    @classmethod
    def from_samples(cls, depth, pulse_rate, period, integrating=True):
        """
        Step response from a recorded open-loop test at a constant pulse rate.

        Parameters
        ----------
        depth : array_like
            Depth samples, m; ``depth[0]`` is taken just before the step.
        pulse_rate : float
            Constant pulse rate of the test, Hz (non-zero).
        period : float
            Sample period of ``depth``, s.
        integrating : bool, optional
            As for the constructor.

        Notes
        -----
        Raw noisy samples give a noisy model, and the paper showed that this ruins control;
        prefer fitting a transfer function (``tether_mpc.tools.identify``) and using
        :meth:`from_transfer_function`.

        """
        depth = np.asarray(depth, dtype=float).ravel()
        if not (math.isfinite(pulse_rate) and pulse_rate != 0.0):
            raise ValueError(f'pulse rate must be a non-zero number of Hz, got {pulse_rate!r}')
        if depth.size < 3:
            raise ValueError('an open-loop test needs at least 3 depth samples')
        return cls((depth[1:] - depth[0]) / pulse_rate, period, integrating)

    def extended(self, length):
        """
        Return the response out to ``length`` samples, past N by the plant's kind.

        An integrating response continues at its last slope; a settling one stays at ``S_N``.
        """
        values = self.coefficients
        n = values.size
        if length <= n:
            return values[:length].copy()
        extra = np.arange(1, length - n + 1)
        slope = (values[-1] - values[-2]) if self.integrating else 0.0
        return np.concatenate([values, values[-1] + slope * extra])


def consecutive_move_times(control_horizon):
    """Return move times at each of the next ``control_horizon`` samples, as the paper."""
    return np.arange(int(control_horizon))


def geometric_move_times(prediction_horizon, control_horizon, last_fraction=0.8):
    """
    Move times spread geometrically over the horizon (move blocking).

    The first moves are consecutive, so the loop stays quick; later ones are further apart,
    so a few moves still shape a long preview, which an integrating plant needs: after its
    last move its rate is held, and a held rate keeps the depth moving.

    Returns
    -------
    numpy.ndarray of int
        Strictly increasing sample offsets, starting at 0, the last near
        ``last_fraction * prediction_horizon``.

    """
    n, nu = int(prediction_horizon), int(control_horizon)
    if not 1 <= nu <= n:
        raise ValueError(f'control horizon must be in 1 .. prediction horizon ({n}), got {nu}')
    if nu == 1:
        return np.zeros(1, dtype=int)
    last = max(float(nu - 1), last_fraction * (n - 1))
    times = np.round(np.geomspace(1.0, last + 1.0, nu) - 1.0).astype(int)
    for j in range(1, nu):  # keep them strictly increasing where rounding merged two
        times[j] = max(times[j], times[j - 1] + 1)
    return np.minimum(times, n - 1 - np.arange(nu)[::-1])


def dynamic_matrix(step_response, prediction_horizon, move_times):
    """
    DMC dynamic matrix ``A`` (N x nu) of the step response.

    Row ``i`` is the prediction ``i + 1`` periods ahead; column ``j`` is the move made
    ``move_times[j]`` periods from now, so ``A[i, j] = S[i - move_times[j]]`` where that index
    is not negative, else 0. With consecutive move times this is the paper's lower-triangular
    Toeplitz matrix (Section 2.1).
    """
    n = int(prediction_horizon)
    times = np.asarray(move_times, dtype=int)
    if times.ndim != 1 or times.size < 1 or times[0] != 0 or np.any(np.diff(times) <= 0) \
            or times[-1] >= n:
        raise ValueError('move times must start at 0, increase strictly and stay inside the '
                         f'horizon of {n} samples, got {times.tolist()}')
    s = step_response.extended(n)
    a = np.zeros((n, times.size))
    for j, start in enumerate(times):
        a[start:, j] = s[:n - start]
    return a
