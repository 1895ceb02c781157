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
Run one cast with both controllers on the same plant and seed, and compare them.

Usage::

    python -m tether_mpc.tools.compare --cast CAST.yaml [--params P.yaml]...
        [--set NODE.PARAM=V]...
        [--seed N] [--plot FILE.png] [--json-out FILE.json]
"""

import argparse
import json
import sys

from .sim import simulate
from ..core.dmc import DMC
from ..core.dmc import PAPER
from ..core.settings import SettingsError
from ..core.settings import shorten
from ..core.trajectory import CastPlanError
from ..io.params import collect_parameters
from ..io.params import config_dir
from ..io.params import load_cast

MODES = (PAPER, DMC)
FIGURES = ('mse_m2', 'true_mse_m2', 'rmse_m', 'max_abs_error_m', 'hold_rmse_m',
           'max_abs_pulse_rate_hz', 'pulse_rate_tv_hz', 'pulses', 'time_at_limit_s')

# The shipped runs of the paper: name, cast, parameter file, and the paper's Table 2 MSE (m^2)
# for the matching tank test (None for the simulated bench casts).
SHIPPED_RUNS = (
    ('bench shallow (Fig. 11)', 'casts/shallow.yaml', 'bench.yaml', None),
    ('bench deep (Fig. 12)', 'casts/deep.yaml', 'bench.yaml', None),
    ('tank test 1, no disturbance', 'casts/tank.yaml', 'tank.yaml', 0.00093275),
    ('tank test 2, cross-current', 'casts/tank.yaml', 'tank_current.yaml', 0.00343450),
    ('tank test 3, displacements', 'casts/tank.yaml', 'tank_displacement.yaml', 0.00104725),
    # The tank bench calibrated to Table 2 (lag, backlash, sensor delay and resolution; see
    # benchmarks/tank_calibration.py).
    ('calibrated tank test 1', 'casts/tank.yaml', 'tank_real.yaml', 0.00093275),
    ('calibrated tank test 2', 'casts/tank.yaml', 'tank_real_current.yaml', 0.00343450),
    ('calibrated tank test 3', 'casts/tank.yaml', 'tank_real_displacement.yaml', 0.00104725),
)


def run_shipped(seed=None):
    """Run every shipped run with both controllers; yield ``(name, table2_mse, runs)``."""
    folder = config_dir()
    for name, cast, params, table2_mse in SHIPPED_RUNS:
        runs = compare(load_cast(folder / cast), collect_parameters([folder / params]), seed)
        yield name, table2_mse, runs


def compare(plan, parameters, seed=None):
    """Return ``{mode: SimulationRun}`` for both controllers on the same plant and seed."""
    return {mode: simulate(plan, parameters, controller=mode, seed=seed) for mode in MODES}


def ratios(runs):
    """``dmc / paper`` of true MSE and of pulse-rate total variation."""
    paper, ours = runs[PAPER].summary, runs[DMC].summary
    return {'true_mse_ratio': ours['true_mse_m2'] / paper['true_mse_m2'],
            'pulse_rate_tv_ratio': ours['pulse_rate_tv_hz'] / paper['pulse_rate_tv_hz']}


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.compare',
                                     description=__doc__)
    parser.add_argument('--cast', required=True, help='cast plan YAML file')
    parser.add_argument('--params', action='append', default=[], help='ROS 2 parameter file')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    parser.add_argument('--seed', type=int, help='sensor noise seed')
    parser.add_argument('--plot', metavar='FILE.png', help='overlay plot of both runs')
    parser.add_argument('--json-out', metavar='FILE.json', help='write both summaries')
    args = parser.parse_args(argv)
    try:
        runs = compare(load_cast(args.cast), collect_parameters(args.params, args.set),
                       args.seed)
    except (CastPlanError, SettingsError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'{"":24s}' + ''.join(f'{mode:>14s}' for mode in MODES))
    for key in FIGURES:
        print(f'{key:24s}' + ''.join(f'{runs[m].summary[key]:14.6g}' for m in MODES))
    for key, value in ratios(runs).items():
        print(f'{key:24s}{value:14.3f}')
    try:
        if args.plot:
            from .plotting import plot_runs
            plot_runs([(mode, runs[mode]) for mode in MODES], args.plot, title=args.cast)
            print(f'plot: {args.plot}')
        if args.json_out:
            with open(args.json_out, 'w', encoding='utf-8') as stream:
                json.dump({**{m: runs[m].summary for m in MODES}, **ratios(runs)}, stream,
                          indent=2, sort_keys=True)
            print(f'summary: {args.json_out}')
    except (OSError, ValueError) as error:  # no such folder, not writable, unknown format
        print(f'error: cannot write the output: {shorten(error, 120)}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
