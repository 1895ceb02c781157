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
Figures of merit of a run: the paper's MSE and what a winch operator cares about.

All errors are depth minus setpoint, in metres. ``mse_m2`` uses the measured depth, as the
paper's Table 2 does; the other error figures use the true depth where it is known (simulation)
and the measured depth otherwise.
"""

import numpy as np


def summarize(time, setpoint, measured_depth, pulse_rate, max_pulse_rate, true_depth=None,
              hold_mask=None):
    """
    Summary metrics of one run.

    Parameters
    ----------
    time : array_like
        Sample times, s (uniformly or not).
    setpoint : array_like
        Depth setpoint at each sample, m.
    measured_depth : array_like
        Depth as measured, m.
    pulse_rate : array_like
        Pulse rate applied from each sample to the next, Hz.
    max_pulse_rate : float
        The pulse limit, Hz (for the time spent at it).
    true_depth : array_like, optional
        True depth, m, when known.
    hold_mask : array_like of bool, optional
        True at samples inside a hold.

    Returns
    -------
    dict
        ``mse_m2``, ``true_mse_m2``, ``rmse_m``, ``max_abs_error_m``, ``hold_rmse_m``,
        ``hold_max_abs_error_m``, ``pulses``, ``max_abs_pulse_rate_hz``, ``pulse_rate_tv_hz``,
        ``time_at_limit_s``, ``samples``, ``duration_s``.

    """
    time = np.asarray(time, dtype=float)
    setpoint = np.asarray(setpoint, dtype=float)
    measured = np.asarray(measured_depth, dtype=float)
    rate = np.asarray(pulse_rate, dtype=float)
    if not (time.shape == setpoint.shape == measured.shape == rate.shape) or time.ndim != 1:
        raise ValueError('time, setpoint, measured_depth and pulse_rate must be 1-D and '
                         'of one length')
    if time.size < 2:
        raise ValueError('a run needs at least 2 samples')
    truth = measured if true_depth is None else np.asarray(true_depth, dtype=float)
    holds = np.zeros(time.shape, bool) if hold_mask is None else np.asarray(hold_mask, bool)
    dt = np.diff(time, append=time[-1] + np.median(np.diff(time)))
    measured_error = measured - setpoint
    error = truth - setpoint
    hold_error = error[holds]
    return {
        'mse_m2': float(np.mean(measured_error ** 2)),
        'true_mse_m2': float(np.mean(error ** 2)),
        'rmse_m': float(np.sqrt(np.mean(error ** 2))),
        'max_abs_error_m': float(np.max(np.abs(error))),
        'hold_rmse_m': float(np.sqrt(np.mean(hold_error ** 2))) if hold_error.size else 0.0,
        'hold_max_abs_error_m': float(np.max(np.abs(hold_error))) if hold_error.size else 0.0,
        'pulses': float(np.sum(np.abs(rate) * dt)),
        'max_abs_pulse_rate_hz': float(np.max(np.abs(rate))),
        'pulse_rate_tv_hz': float(np.sum(np.abs(np.diff(rate, prepend=0.0)))),
        'time_at_limit_s': float(np.sum(dt[np.abs(rate) >= max_pulse_rate * (1.0 - 1e-9)])),
        'samples': int(time.size),
        'duration_s': float(time[-1] - time[0] + dt[-1]),
    }
