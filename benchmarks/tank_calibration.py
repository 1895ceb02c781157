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
The calibrated tank bench against the paper's Table 2: both controllers, as Markdown tables.

    .venv/bin/python benchmarks/tank_calibration.py [--seeds N]

For each of the paper's three tank tests (config/tank_real*.yaml with config/casts/tank.yaml),
``paper`` mode's measured-depth MSE beside Table 2's, their ratio (the target: within a factor
of 2), the lag on the descent, the hold's amplitude, and ``dmc`` mode's figures and ratios. With
``--seeds N`` it also prints the spread of the ratio over seeds 1..N. Last, the status of
``dmc`` mode's issue 14 targets on each test: at most half the paper's true MSE and a tenth of
its pulse-rate total variation, and noise-free, within 1.2x of the revealed yardstick (a run
with a sudden disturbance) or 1e-6 m^2 of the clairvoyant one (``tools/yardstick.py``).
"""

import argparse
from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tether_mpc.core.dmc import DMC  # noqa: E402
from tether_mpc.core.dmc import PAPER  # noqa: E402
from tether_mpc.io.params import collect_parameters  # noqa: E402
from tether_mpc.io.params import config_dir  # noqa: E402
from tether_mpc.io.params import load_cast  # noqa: E402
from tether_mpc.tools.compare import compare  # noqa: E402
from tether_mpc.tools.compare import ratios  # noqa: E402
from tether_mpc.tools.compare import SHIPPED_RUNS  # noqa: E402
from tether_mpc.tools.yardstick import yardsticks  # noqa: E402

CALIBRATED = tuple(run for run in SHIPPED_RUNS if run[2].startswith('tank_real'))
DESCENT = (0.0, 8.0)  # s: the cast's first move, 0 -> 0.5 m
HOLD = (14.0, 23.0)  # s: the 0.25 m hold, after a second to settle
# Issue 14's targets for dmc mode, same plant and seed: true MSE and pulse-rate total
# variation as fractions of paper mode's; noise-free, a multiple of the revealed yardstick
# (runs with a sudden disturbance) or a margin over the clairvoyant one (m^2), as in
# benchmarks/shipped_runs.py.
MSE_RATIO_TARGET = 0.5
TV_RATIO_TARGET = 0.1
REVEALED_MULTIPLE = 1.2
CLAIRVOYANT_MARGIN = 1e-6  # m^2


def descent_lag(run):
    """
    Return the mean delay of the measured depth behind the setpoint on the descent, s.

    The delay at each depth the setpoint passes between 10 % and 90 % of the move, where the
    measured depth (smoothed over 0.25 s) first reaches it.
    """
    window = (run.time >= DESCENT[0]) & (run.time < DESCENT[1])
    time, setpoint = run.time[window], run.setpoint[window]
    kernel = np.ones(5) / 5.0
    measured = np.convolve(run.measured_depth[window], kernel, mode='same')
    delays = []
    for level in np.linspace(0.05, 0.45, 9):
        reached = np.nonzero(measured >= level)[0]
        if reached.size:
            delays.append(time[reached[0]] - time[np.nonzero(setpoint >= level)[0][0]])
        else:
            delays.append(DESCENT[1] - time[np.nonzero(setpoint >= level)[0][0]])
    return float(np.mean(delays))


def figures(run):
    """Return the calibration's figures of one run."""
    error = run.measured_depth - run.setpoint
    descent = (run.time >= DESCENT[0]) & (run.time < DESCENT[1])
    hold = (run.time >= HOLD[0]) & (run.time < HOLD[1])
    at_limit = np.nonzero(np.abs(run.pulse_rate) >= run.max_pulse_rate * (1.0 - 1e-9))[0]
    return {'mse_m2': run.summary['mse_m2'], 'true_mse_m2': run.summary['true_mse_m2'],
            'descent_lag_s': descent_lag(run),
            'descent_max_error_m': float(np.abs(error[descent]).max()),
            'hold_amplitude_m': float(np.abs(error[hold]).max()),
            'hold_rms_m': float(np.sqrt(np.mean(error[hold] ** 2))),
            'first_at_limit_s': float(run.time[at_limit[0]]) if at_limit.size else None,
            'pulse_rate_tv_hz': run.summary['pulse_rate_tv_hz'],
            'safety_stops': sum('stall' in reason or 'overrun' in reason
                                for _, reason in run.safety_holds)}


def noise_free_target(cast, params):
    """
    Return ``(dmc true MSE m^2, yardstick m^2, kind, met)`` of one test, noise-free.

    ``kind`` is ``'revealed'`` where a sudden disturbance shows during the run, else
    ``'clairvoyant'``.
    """
    folder = config_dir()
    plan, parameters = load_cast(folder / cast), collect_parameters([folder / params])
    bounds = yardsticks(plan, parameters)
    parameters.setdefault('sim_plant', {})['noise_std'] = 0.0
    ours = compare(plan, parameters)[DMC].summary['true_mse_m2']
    if bounds['reveal_times_s']:
        bound = bounds['revealed_mse_m2']
        return ours, bound, 'revealed', ours <= REVEALED_MULTIPLE * bound
    bound = bounds['clairvoyant_mse_m2']
    return ours, bound, 'clairvoyant', ours - bound <= CLAIRVOYANT_MARGIN


def print_targets(results):
    """Print whether dmc mode meets issue 14's targets on each calibrated test."""
    print('\n| run | true MSE dmc/paper | <= 0.5 | pulse-rate TV dmc/paper | <= 0.1 | '
          'noise-free dmc true MSE | yardstick | target | met |')
    print('|---' * 9 + '|')
    for (name, cast, params, _), (_, _, runs) in zip(CALIBRATED, results):
        ratio = ratios(runs)
        ours, bound, kind, met = noise_free_target(cast, params)
        target = (f'<= {REVEALED_MULTIPLE:g}x revealed (is {ours / bound:.3g}x)'
                  if kind == 'revealed' else
                  f'<= clairvoyant + {CLAIRVOYANT_MARGIN:g} (is +{ours - bound:.3g})')
        print(f'| {name} | {ratio["true_mse_ratio"]:.3f} | '
              f'{_status(ratio["true_mse_ratio"] <= MSE_RATIO_TARGET)} | '
              f'{ratio["pulse_rate_tv_ratio"]:.3f} | '
              f'{_status(ratio["pulse_rate_tv_ratio"] <= TV_RATIO_TARGET)} | {ours:.4g} | '
              f'{bound:.4g} {kind} | {target} | {_status(met)} |')


def _status(met):
    return 'met' if met else 'not met'


def main(argv=None):
    """Print the tables."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seeds', type=int, default=1, help='seeds 1..N for the spread')
    args = parser.parse_args(argv)
    folder = config_dir()
    results = [(name, table2, compare(load_cast(folder / cast),
                                      collect_parameters([folder / params])))
               for name, cast, params, table2 in CALIBRATED]
    print('| run | Table 2 MSE | paper mse_m2 | ratio | within 2x | descent lag s | '
          'descent max error m | hold +- m | hold RMS m | first at 1500 Hz s |')
    print('|---' * 10 + '|')
    for name, table2, runs in results:
        f = figures(runs[PAPER])
        ratio = f['mse_m2'] / table2
        limit = f'{f["first_at_limit_s"]:.2f}' if f['first_at_limit_s'] is not None else '-'
        print(f'| {name} | {table2:.4g} | {f["mse_m2"]:.4g} | {ratio:.2f} | '
              f'{"yes" if 0.5 <= ratio <= 2.0 else "NO"} | {f["descent_lag_s"]:.2f} | '
              f'{f["descent_max_error_m"]:.3f} | {f["hold_amplitude_m"]:.3f} | '
              f'{f["hold_rms_m"]:.3f} | {limit} |')
    largest = max(results, key=lambda result: result[2][PAPER].summary['mse_m2'])[0]
    print(f'\nLargest paper-mode MSE: {largest} (the paper: test 2).')
    # What the paper describes for test 1 (Section 3.2, Fig. 18) beside what is reproduced.
    test1 = figures(results[0][2][PAPER])
    print(f'Test 1 against the paper: hold +-{test1["hold_amplitude_m"]:.3f} m (the paper: '
          f'+-0.02 m, {test1["hold_amplitude_m"] / 0.02:.1f}x); descent max error '
          f'{test1["descent_max_error_m"]:.3f} m (the paper: about 0.05 m); mean descent lag '
          f'{test1["descent_lag_s"]:.2f} s (the paper: a visible lag, about 0.5 s from its '
          'figure). Missing: an effect that delays the payload on the moves without '
          "destabilising the dead-beat loop (paper mode's error here is a limit cycle).\n")
    print('| run | controller | mse_m2 | true_mse_m2 | descent lag s | hold +- m | '
          'pulse_rate_tv_hz | safety stops | true MSE dmc/paper | pulse-rate TV dmc/paper |')
    print('|---' * 10 + '|')
    for name, _, runs in results:
        ratio = ratios(runs)
        for mode in (PAPER, DMC):
            f = figures(runs[mode])
            tail = (f'{ratio["true_mse_ratio"]:.3f} | {ratio["pulse_rate_tv_ratio"]:.3f}'
                    if mode == DMC else ' | ')
            print(f'| {name} | {mode} | {f["mse_m2"]:.4g} | {f["true_mse_m2"]:.4g} | '
                  f'{f["descent_lag_s"]:.2f} | {f["hold_amplitude_m"]:.3f} | '
                  f'{f["pulse_rate_tv_hz"]:.4g} | {f["safety_stops"]} | {tail} |')
    print_targets(results)
    if args.seeds > 1:
        print(f'\n| run | paper mse_m2 / Table 2 over seeds 1..{args.seeds}: min | median | '
              'max |')
        print('|---|---|---|---|')
        for name, cast, params, table2 in CALIBRATED:
            values = [compare(load_cast(folder / cast), collect_parameters([folder / params]),
                              seed)[PAPER].summary['mse_m2'] / table2
                      for seed in range(1, args.seeds + 1)]
            print(f'| {name} | {min(values):.2f} | {np.median(values):.2f} | '
                  f'{max(values):.2f} |')


if __name__ == '__main__':
    main()
