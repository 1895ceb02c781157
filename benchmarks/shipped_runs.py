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
Both controllers on every shipped run: the comparison table of docs/benchmarks.md, as Markdown.

    .venv/bin/python benchmarks/shipped_runs.py

The last table puts each controller's noise-free true MSE beside the physical limit's two
yardsticks (``tether_mpc.tools.yardstick``: clairvoyant and revealed) and the issue 14 targets.
"""

from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tether_mpc.io.params import collect_parameters  # noqa: E402
from tether_mpc.io.params import config_dir  # noqa: E402
from tether_mpc.io.params import load_cast  # noqa: E402
from tether_mpc.tools.compare import compare  # noqa: E402
from tether_mpc.tools.compare import FIGURES  # noqa: E402
from tether_mpc.tools.compare import MODES  # noqa: E402
from tether_mpc.tools.compare import run_shipped  # noqa: E402
from tether_mpc.tools.compare import SHIPPED_RUNS  # noqa: E402
from tether_mpc.tools.spread import ENSEMBLE  # noqa: E402
from tether_mpc.tools.spread import shipped_ensembles  # noqa: E402
from tether_mpc.tools.yardstick import yardsticks  # noqa: E402

# Issue 14's targets, noise-free: with a sudden disturbance, dmc within this multiple of the
# revealed yardstick; without one, within this much (m^2) of the clairvoyant.
REVEALED_MULTIPLE = 1.2
CLAIRVOYANT_MARGIN = 1e-6  # m^2


def yardstick_rows():
    """Yield ``(name, yardsticks, {mode: noise-free true MSE m^2})`` of every shipped run."""
    folder = config_dir()
    for name, cast, params, _ in SHIPPED_RUNS:
        plan = load_cast(folder / cast)
        parameters = collect_parameters([folder / params])
        bounds = yardsticks(plan, parameters)
        parameters.setdefault('sim_plant', {})['noise_std'] = 0.0
        runs = compare(plan, parameters)
        yield name, bounds, {mode: runs[mode].summary['true_mse_m2'] for mode in MODES}


# A yardstick below this is zero to the solver's accuracy (the motor can follow the cast
# exactly): a multiple of it says nothing.
ZERO_MSE = 1e-12  # m^2


def _multiple(value, bound):
    return f'{value / bound:.3g}x' if bound > ZERO_MSE else '- (bound 0)'


def print_yardsticks():
    """Print the noise-free table: each controller against the two yardsticks."""
    print('Noise-free (sim_plant.noise_std = 0): true MSE, m^2, against the physical limit '
          '(tools/yardstick.py).')
    print()
    print('| run | clairvoyant | revealed | paper | paper / clairvoyant | paper / revealed | '
          'dmc | dmc / clairvoyant | dmc / revealed | target | met |')
    print('|---' * 11 + '|')
    for name, bounds, achieved in yardstick_rows():
        clairvoyant, late = bounds['clairvoyant_mse_m2'], bounds['revealed_mse_m2']
        paper, ours = achieved[MODES[0]], achieved[MODES[1]]
        if bounds['reveal_times_s']:  # a sudden disturbance: the revealed yardstick
            target = (f'dmc <= {REVEALED_MULTIPLE:g} x revealed (paper '
                      f'{_multiple(paper, late)})')
            met = ours <= REVEALED_MULTIPLE * late
        else:
            target = f'dmc - clairvoyant <= {CLAIRVOYANT_MARGIN:g} (is {ours - clairvoyant:.3g})'
            met = ours - clairvoyant <= CLAIRVOYANT_MARGIN
        print(f'| {name} | {clairvoyant:.4g} | {late:.4g} | {paper:.4g} | '
              f'{_multiple(paper, clairvoyant)} | {_multiple(paper, late)} | {ours:.4g} | '
              f'{_multiple(ours, clairvoyant)} | {_multiple(ours, late)} | {target} | '
              f'{"yes" if met else "no"} |')


def main():
    """Print the table."""
    results = list(run_shipped())
    print('| run | controller | ' + ' | '.join(FIGURES) + ' |')
    print('|---' * (len(FIGURES) + 2) + '|')
    for name, _, runs in results:
        for mode in MODES:
            cells = ' | '.join(f'{runs[mode].summary[key]:.4g}' for key in FIGURES)
            print(f'| {name} | {mode} | {cells} |')
    print()
    print(f'Ratios against the mean of the paper over {ENSEMBLE} runs nudged at 1e-12 '
          '(tools/spread.py): its figures are one draw of the band beside them.')
    print()
    print('| run | true MSE, dmc / paper | paper true MSE, min..max | pulse-rate TV, dmc / paper '
          '| dmc mse_m2 | paper Table 2 MSE |')
    print('|---|---|---|---|---|---|')
    for name, table2, figures in shipped_ensembles():
        paper = figures[MODES[0]]['true_mse_m2']
        table2_text = f'{table2:.4g}' if table2 is not None else '(simulation only)'
        print(f'| {name} | {figures["true_mse_ratio"]:.3f} | {paper["min"]:.4g}..'
              f'{paper["max"]:.4g} | {figures["pulse_rate_tv_ratio"]:.3f} | '
              f'{figures["dmc_summary"]["mse_m2"]:.3g} | {table2_text} |')
    print()
    print_yardsticks()


if __name__ == '__main__':
    main()
