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
Identify the winch from an open-loop test: depth per pulse (the integrator gain) and lag.

Usage::

    python -m tether_mpc.tools.identify BAG_OR_RUN_DIR [--out PARAMS.yaml] [--namespace NS]

The model is the controller's: ``depth(t) = depth(0) + K * integral of r_f``, where ``r_f``
follows the applied pulse rate ``r`` through a first-order lag ``tau``. For each ``tau`` on a
grid (then refined) ``K`` and the start depth are a linear least-squares fit; the ``tau`` with
the smallest residual wins. Uncertainties (1 sigma) come from the residual noise: for ``K``
the least-squares standard error, for ``tau`` the curvature of the residual. It warns when the
data cannot support a fit (too short, too little travel for the noise, no rate changes for
the lag). A record that starts with the motor running (its lag state unknown) is fitted from
the end of its first rest, with a warning. It writes a parameter file for ``dmc_controller``
(``model_gain``, ``model_lag``, ``noise_std``). The paper did this with MATLAB's System
Identification Toolbox.
"""

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
import sys

import numpy as np

from ..core.dmc import DmcSettings
from ..io.params import NODE_KEY

LAG_GRID = np.concatenate([[0.0], np.geomspace(0.005, 5.0, 60)])  # s


@dataclass
class Identification:
    """An identified plant, with 1-sigma uncertainties and warnings."""

    gain: float           # m/pulse
    gain_std: float
    lag: float            # s
    lag_std: float
    noise_std: float      # m, residual
    samples: int
    warnings: list

    def parameters_text(self, source=''):
        """Return a ROS 2 parameter file that sets the controller's model to this fit."""
        lines = [f'# Identified from {source}' if source else '# Identified plant',
                 f'# gain {self.gain:.6g} +/- {self.gain_std:.2g} m/pulse (1 sigma), lag '
                 f'{self.lag:.4g} +/- {self.lag_std:.2g} s, residual {self.noise_std:.3g} m, '
                 f'{self.samples} samples']
        lines += [f'# warning: {text}' for text in self.warnings]
        # The controller's noise_std has a range its estimator is stable in: stay inside it.
        spec = DmcSettings.specs()['noise_std'][1]
        noise_std = min(max(self.noise_std, spec.low), spec.high)
        if noise_std != self.noise_std:
            lines.append(f'# warning: noise_std {self.noise_std:.3g} m limited to its range '
                         f'{spec.low:g} .. {spec.high:g} m')
        lines += [f"'{NODE_KEY.format(node='dmc_controller')}':", '  ros__parameters:',
                  f'    model_gain: {self.gain:.6g}', f'    model_lag: {self.lag:.4g}',
                  f'    noise_std: {noise_std:.3g}', '']
        return '\n'.join(lines)


def lagged_travel(time, pulse_rate, lag):
    """
    Pulses travelled since ``time[0]`` by a rate held over each interval through a lag.

    Parameters
    ----------
    time : array_like
        Sample times, s.
    pulse_rate : array_like
        Rate applied from each sample to the next, Hz.
    lag : float
        First-order lag, s (0: none).

    Returns
    -------
    numpy.ndarray
        Cumulative pulses at each sample time.

    """
    time = np.asarray(time, float)
    rate = np.asarray(pulse_rate, float)
    dt = np.diff(time)
    if lag <= 0.0:
        return np.concatenate([[0.0], np.cumsum(rate[:-1] * dt)])
    decay = np.exp(-dt / lag)
    travel = np.zeros(time.size)
    state = 0.0  # the lagged rate, starting at rest
    for k, (u, d, step) in enumerate(zip(rate[:-1], decay, dt)):
        travel[k + 1] = travel[k] + u * step + (state - u) * lag * (1.0 - d)
        state = u + (state - u) * d
    return travel


def _fit(depth, travel):
    """Least squares ``depth = d0 + K travel``: return ``(K, d0, rss)``."""
    design = np.column_stack([travel, np.ones_like(travel)])
    (gain, start), *_ = np.linalg.lstsq(design, depth, rcond=None)
    residual = depth - design @ np.array([gain, start])
    return gain, start, float(residual @ residual)


def identify(time, depth, pulse_rate):
    """
    Fit the integrator gain and lag to an open-loop record.

    Parameters
    ----------
    time : array_like
        Depth sample times, s.
    depth : array_like
        Measured depth, m.
    pulse_rate : array_like
        Pulse rate applied from each sample to the next, Hz.

    Returns
    -------
    Identification

    """
    time, depth, rate = (np.asarray(a, float) for a in (time, depth, pulse_rate))
    if not (time.shape == depth.shape == rate.shape) or time.ndim != 1:
        raise ValueError('time, depth and pulse_rate must be 1-D and of one length')
    warnings = []
    moving = rate != 0.0
    if moving[0]:
        # The lag starts from rest in the model: a record that starts in motion (a recorder
        # that joined late) is fitted from the end of its first rest, the lag most settled.
        rest = np.flatnonzero(~moving)
        if rest.size == 0:
            raise ValueError('the motor never stops in the record: it cannot be fitted from rest')
        # The last sample of the first run at rest:
        first = rest[0] + int(np.argmax(np.append(moving[rest[0]:], True))) - 1
        warnings.append(f'the record starts with the motor running: its first '
                        f'{time[first] - time[0]:.2f} s are left out')
        time, depth, rate = time[first:], depth[first:], rate[first:]
    if time.size < 20:
        raise ValueError(f'{time.size} samples cannot support a fit (need at least 20)')
    rss = np.array([_fit(depth, lagged_travel(time, rate, lag))[2] for lag in LAG_GRID])
    best = int(np.argmin(rss))
    low, high = LAG_GRID[max(best - 1, 0)], LAG_GRID[min(best + 1, LAG_GRID.size - 1)]
    # Golden-section refinement between the neighbours of the best grid point.
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(30):
        a, b = high - ratio * (high - low), low + ratio * (high - low)
        if _fit(depth, lagged_travel(time, rate, a))[2] < _fit(
                depth, lagged_travel(time, rate, b))[2]:
            high = b
        else:
            low = a
    lag = 0.5 * (low + high) if best > 0 or low > 1e-4 else 0.0
    travel = lagged_travel(time, rate, lag)
    gain, _, best_rss = _fit(depth, travel)
    dof = max(time.size - 3, 1)
    sigma2 = best_rss / dof
    spread = float(np.sum((travel - travel.mean()) ** 2))
    gain_std = math.sqrt(sigma2 / spread) if spread > 0.0 else math.inf
    lag_std = _lag_std(time, depth, rate, lag, sigma2)
    if not abs(gain) > 10.0 * gain_std:
        warnings.append(f'the gain is not well determined ({gain:.3g} +/- {gain_std:.2g} '
                        'm/pulse): run the motor longer or faster for the sensor noise')
    changes = int(np.sum(np.abs(np.diff(rate)) > 0.1 * max(np.max(np.abs(rate)), 1e-9)))
    if changes < 2:
        warnings.append('fewer than two changes of pulse rate: the lag cannot be told apart')
    elif lag_std > max(0.5 * lag, 0.05):
        warnings.append(f'the lag is not well determined ({lag:.3g} +/- {lag_std:.2g} s)')
    if best == LAG_GRID.size - 1:
        warnings.append(f'the best lag is at the end of the search ({LAG_GRID[-1]:g} s)')
    return Identification(float(gain), gain_std, float(lag), lag_std,
                          math.sqrt(sigma2), int(time.size), warnings)


def _lag_std(time, depth, rate, lag, sigma2):
    """1-sigma uncertainty of the lag from the residual's curvature (profile likelihood)."""
    step = max(0.05 * lag, 0.01)
    around = [max(lag - step, 0.0), lag, lag + step]
    values = [_fit(depth, lagged_travel(time, rate, t))[2] for t in around]
    width = around[2] - around[0]
    curvature = (values[2] - 2.0 * values[1] + values[0]) / (0.5 * width) ** 2 \
        if around[0] > 0.0 else (values[2] - values[1]) * 2.0 / step ** 2
    return math.sqrt(2.0 * sigma2 / curvature) if curvature > 0.0 else math.inf


def load_open_loop(path, namespace=None):
    """Return ``(time, depth, pulse_rate)`` from a bag (or a run folder holding ``bag/``)."""
    from .report import find_bag
    from .report import read_recorded
    from ..io.runs import rebuild_run
    bag = find_bag(path)
    messages = read_recorded(bag)
    depths = sorted(t for t in messages if t.endswith('/depth'))
    if namespace is not None:
        depths = [t for t in depths if t == f'/{namespace.strip("/")}/depth'.replace('//', '/')]
    if not depths:
        raise ValueError(f'{bag}: no depth topic recorded')
    prefix = depths[0][:-len('depth')]
    records = {'depth': [(t, m.data) for t, m in messages[depths[0]]],
               'pulse_rate': [(t, m.data) for t, m in messages.get(prefix + 'winch/pulse_rate',
                                                                   [])]}
    if not records['pulse_rate']:
        raise ValueError(f'{bag}: no {prefix}winch/pulse_rate recorded')
    # Only where both were recorded: a depth reading without a known rate would read as rest.
    start = max(records['depth'][0][0], records['pulse_rate'][0][0])
    end = min(records['depth'][-1][0], records['pulse_rate'][-1][0]) + 1e-6
    run = rebuild_run(records, [], start, end, 1.0)
    return run.time, run.measured_depth, run.pulse_rate


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.identify',
                                     description='Fit the winch gain and lag to an open-loop '
                                                 'recording.')
    parser.add_argument('bag', help='bag folder, or a run folder holding bag/')
    parser.add_argument('--out', help='parameter file to write (default: BAG/identified.yaml)')
    parser.add_argument('--namespace', help='the stack namespace in the bag, if several')
    args = parser.parse_args(argv)
    try:
        time, depth, rate = load_open_loop(args.bag, args.namespace)
        result = identify(time, depth, rate)
    except (ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'gain  {result.gain:.6g} +/- {result.gain_std:.2g} m/pulse (1 sigma)')
    print(f'lag   {result.lag:.4g} +/- {result.lag_std:.2g} s')
    print(f'noise {result.noise_std:.3g} m (residual), {result.samples} samples')
    for text in result.warnings:
        print(f'warning: {text}', file=sys.stderr)
    out = Path(args.out) if args.out else Path(args.bag) / 'identified.yaml'
    out.write_text(result.parameters_text(args.bag))
    print(f'parameters: {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
