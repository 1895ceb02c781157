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
How far a run's figures move when its arithmetic moves at the level of rounding.

The paper's dead-beat controller saturates and limit-cycles on noisy depth, so a difference
in the last bits of a matrix product (another BLAS kernel, another CPU) sends it down another
path: the same run on two x86-64 machines with the same wheels gave its true MSE on tank test
3 as 1.46e-4 and 1.23e-4 m^2. A figure pinned from one machine is then one draw of a
distribution. This module draws that distribution on one machine: the controller's model
gain moved by ``k * 1e-12`` relative (k = 0, 1, -1, 2, -2, ...), which changes every
product the controller forms at the level of rounding and nothing a person could measure.

The pinned comparisons use the *ensemble*: the mean of the paper's figure over the nudged
runs, whose spread is the single run's divided by the square root of their count, against
``dmc``'s figure, which moves by less than 1e-9 relative under the same nudges (it neither
saturates nor limit-cycles on these runs). ``benchmarks/figure_spread.py`` prints the bands.

Usage::

    python -m tether_mpc.tools.spread [--count N] [--run NAME]...
"""

import argparse
import math
import sys

import numpy as np

from .compare import SHIPPED_RUNS
from .sim import node_configs
from .sim import simulate
from ..core import dmc
from ..core.settings import WinchLimits
from ..io.params import collect_parameters
from ..io.params import config_dir
from ..io.params import load_cast

ROUNDING = 1e-12
# How many nudged runs the pinned comparisons average: the mean's spread is a quarter of one
# run's (docs/benchmarks.md, "How far the figures move with rounding").
ENSEMBLE = 16
# What dmc must reach on each shipped run, as (true MSE, pulse-rate TV) over the paper's
# ensemble mean: the targets, half the MSE and a tenth of the variation, but where they are out
# of physical reach (docs/benchmarks.md, "Where the targets are not met"); there the bound is
# the figure reached plus four standard deviations of a 16-run mean, from an 81-run ensemble
# (benchmarks/figure_spread.py), so that a regression fails but another CPU does not.
TARGET = (0.5, 0.1)
BOUNDS = {'tank test 3, displacements': (0.8, 0.15),
          'calibrated tank test 2': (0.5, 0.2)}
# The ratios compare.ratios gives for one run, and the figure each is of.
RATIOS = {'true_mse_ratio': 'true_mse_m2', 'pulse_rate_tv_ratio': 'pulse_rate_tv_hz'}


def nudges(count):
    """Return the first ``count`` multipliers k of the rounding step: 0, 1, -1, 2, -2, ..."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f'count must be a whole number of runs >= 1, got {count!r}')
    return [(k + 1) // 2 * (1 if k % 2 else -1) for k in range(count)]


def nudged(parameters, step, relative=ROUNDING):
    """
    Return ``parameters`` with the controller's model gain moved by ``step * relative``.

    Parameters
    ----------
    parameters : dict
        Merged parameters ``{node: {param: value}}``.
    step : int
        Multiplier of ``relative``; 0 gives the parameters unchanged.
    relative : float
        Relative size of one step (1e-12: rounding, not a measurable change).

    Returns
    -------
    dict
        A new mapping; ``parameters`` is not modified.

    """
    if step == 0:
        return parameters
    _, controller_cfg, _, _ = node_configs(parameters)
    gain = dmc.model_gain(controller_cfg[dmc.DmcSettings], controller_cfg[WinchLimits])
    result = {node: dict(values) for node, values in parameters.items()}
    result.setdefault('dmc_controller', {})['model_gain'] = gain * (1.0 + step * relative)
    return result


def band(values):
    """Return ``{'min', 'median', 'max', 'mean', 'std'}`` of a sequence of figures."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        raise ValueError('band of no figures')
    return {'min': float(values.min()), 'median': float(np.median(values)),
            'max': float(values.max()), 'mean': float(values.mean()),
            'std': float(values.std(ddof=1)) if values.size > 1 else 0.0}


def ensemble(plan, parameters, mode, count=ENSEMBLE, seed=None):
    """
    Run one cast ``count`` times with the model gain nudged at the level of rounding.

    Returns
    -------
    list of dict
        The runs' summaries, the un-nudged run first.

    """
    return [simulate(plan, nudged(parameters, k), controller=mode, seed=seed).summary
            for k in nudges(count)]


def ensemble_ratios(plan, parameters, count=ENSEMBLE, seed=None, dmc_count=1):
    """
    ``dmc`` against the mean of the paper's figures over ``count`` nudged runs.

    Returns
    -------
    dict
        ``true_mse_ratio`` and ``pulse_rate_tv_ratio`` (dmc over the paper's ensemble mean),
        ``paper`` and ``dmc``: ``{figure: band}`` over their runs, and ``dmc_summary``.

    """
    paper = ensemble(plan, parameters, dmc.PAPER, count, seed)
    ours = ensemble(plan, parameters, dmc.DMC, dmc_count, seed)
    bands = {mode: {key: band([run[key] for run in runs]) for key in RATIOS.values()}
             for mode, runs in ((dmc.PAPER, paper), (dmc.DMC, ours))}
    figures = {ratio: ours[0][key] / bands[dmc.PAPER][key]['mean']
               for ratio, key in RATIOS.items()}
    return {**figures, **bands, 'dmc_summary': ours[0]}


def shipped_ensembles(count=ENSEMBLE, names=None, dmc_count=1, seed=None):
    """Yield ``(name, table2_mse, ensemble_ratios(...))`` for the shipped runs (or ``names``)."""
    folder = config_dir()
    for name, cast, params, table2_mse in SHIPPED_RUNS:
        if names and name not in names:
            continue
        figures = ensemble_ratios(load_cast(folder / cast), collect_parameters([folder / params]),
                                  count, seed, dmc_count)
        yield name, table2_mse, figures


def relative_spread(figure_band):
    """``(max - min) / |median|`` of a band; 0 for a band of zeros."""
    scale = abs(figure_band['median'])
    return (figure_band['max'] - figure_band['min']) / scale if scale > 0.0 else 0.0


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.spread',
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--count', type=int, default=ENSEMBLE,
                        help=f'nudged runs per controller (default {ENSEMBLE})')
    parser.add_argument('--run', action='append', default=[],
                        help='a shipped run by name (default: all)')
    args = parser.parse_args(argv)
    known = {name for name, *_ in SHIPPED_RUNS}
    unknown = [name for name in args.run if name not in known]
    if unknown or args.count < 1:
        print(f'error: unknown run {unknown[0]!r} (known: {", ".join(sorted(known))})'
              if unknown else 'error: --count must be at least 1', file=sys.stderr)
        return 2
    print(f'{"run":30s} {"paper true MSE min..max":>24s} {"dmc spread":>10s} '
          f'{"ratio to mean":>13s}')
    for name, _, figures in shipped_ensembles(args.count, args.run, dmc_count=min(3, args.count)):
        paper = figures[dmc.PAPER]['true_mse_m2']
        ours = figures[dmc.DMC]['true_mse_m2']
        spread = relative_spread(ours)
        print(f'{name:30s} {paper["min"]:11.4e}..{paper["max"]:11.4e} '
              f'{spread:10.1e} {figures["true_mse_ratio"]:13.3f}')
        if not math.isfinite(figures['true_mse_ratio']):
            return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
