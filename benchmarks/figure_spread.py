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


r"""
How far the shipped runs' figures move with rounding, and the margins the pinned tests take.

    .venv/bin/python benchmarks/figure_spread.py [--count 81]

Each shipped run with the controller's model gain nudged by k * 1e-12 relative
(``tether_mpc.tools.spread``): the paper's true MSE over ``--count`` nudged runs (mean, the
standard deviation of one run and of the 16-run mean the tests average, min..max), how far
``dmc`` moves under three nudges, dmc over the paper's mean, and the bound the suite pins with
the margin that spread leaves (four standard deviations of the mean). Then tank test 3 on
noise seeds 1-5 for scale: another seed is another cast, not rounding.

Another BLAS kernel by hand, in that command alone (never in tests or CI)::

    OPENBLAS_CORETYPE=Prescott .venv/bin/python -m tether_mpc.tools.spread \
        --run 'tank test 3, displacements'
"""

import argparse
from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tether_mpc.core import dmc  # noqa: E402
from tether_mpc.io.params import collect_parameters  # noqa: E402
from tether_mpc.io.params import config_dir  # noqa: E402
from tether_mpc.io.params import load_cast  # noqa: E402
from tether_mpc.tools.compare import compare  # noqa: E402
from tether_mpc.tools.compare import ratios  # noqa: E402
from tether_mpc.tools.compare import SHIPPED_RUNS  # noqa: E402
from tether_mpc.tools.spread import band  # noqa: E402
from tether_mpc.tools.spread import BOUNDS  # noqa: E402
from tether_mpc.tools.spread import ENSEMBLE  # noqa: E402
from tether_mpc.tools.spread import ensemble  # noqa: E402
from tether_mpc.tools.spread import relative_spread  # noqa: E402
from tether_mpc.tools.spread import TARGET  # noqa: E402

SIGMAS = 4.0


def main(argv=None):
    """Print the spread table as Markdown; exit 1 if a pinned bound is inside the spread."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--count', type=int, default=81, help='nudged paper runs per run')
    args = parser.parse_args(argv)
    folder = config_dir()
    print(f'Paper true MSE over {args.count} runs nudged at 1e-12 (m^2); dmc over 3. '
          f'"sd" is of one run, "sd of mean" of the {ENSEMBLE}-run mean the tests use.')
    print()
    print('| run | paper mean | sd | sd of mean | paper min..max | dmc moved by | '
          f'dmc / paper mean | + {SIGMAS:g} sd | pinned bound | TV ratio | TV bound | holds |')
    print('|---' * 12 + '|')
    failed = []
    for name, cast, params, _ in SHIPPED_RUNS:
        plan, parameters = load_cast(folder / cast), collect_parameters([folder / params])
        paper = ensemble(plan, parameters, dmc.PAPER, args.count)
        ours = ensemble(plan, parameters, dmc.DMC, 3)
        mse = band([run['true_mse_m2'] for run in paper])
        tv = band([run['pulse_rate_tv_hz'] for run in paper])
        ratio = ours[0]['true_mse_m2'] / mse['mean']
        tv_ratio = ours[0]['pulse_rate_tv_hz'] / tv['mean']
        sd_mean = mse['std'] / np.sqrt(ENSEMBLE) / mse['mean']  # relative
        high = ratio * (1.0 + SIGMAS * sd_mean)
        bound, tv_bound = BOUNDS.get(name, TARGET)
        tv_high = tv_ratio * (1.0 + SIGMAS * tv['std'] / np.sqrt(ENSEMBLE) / tv['mean'])
        holds = high < bound and tv_high < tv_bound
        if not holds:
            failed.append(name)
        moved = relative_spread(band([run['true_mse_m2'] for run in ours]))
        print(f'| {name} | {mse["mean"]:.4g} | {mse["std"] / mse["mean"]:.1%} | {sd_mean:.1%} '
              f'| {mse["min"]:.4g}..{mse["max"]:.4g} | {moved:.0e} | {ratio:.3f} | '
              f'{high:.3f} | {bound:g} | {tv_ratio:.3f} | {tv_bound:g} | '
              f'{"yes" if holds else "NO"} |')
    print()
    name, cast, params, _ = SHIPPED_RUNS[4]
    plan, parameters = load_cast(folder / cast), collect_parameters([folder / params])
    per_seed = [ratios(compare(plan, parameters, seed))['true_mse_ratio'] for seed in range(1, 6)]
    print(f'{name}, true MSE dmc / paper (one run each) on noise seeds 1-5: '
          + ', '.join(f'{value:.3f}' for value in per_seed))
    if failed:
        print(f'FAILED: a pinned bound is within {SIGMAS:g} sd of the figure on: '
              + ', '.join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
