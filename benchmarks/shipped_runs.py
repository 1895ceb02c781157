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
"""

from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tether_mpc.tools.compare import FIGURES  # noqa: E402
from tether_mpc.tools.compare import MODES  # noqa: E402
from tether_mpc.tools.compare import ratios  # noqa: E402
from tether_mpc.tools.compare import run_shipped  # noqa: E402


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
    print('| run | true MSE, dmc / paper | pulse-rate TV, dmc / paper | dmc mse_m2 | '
          'paper Table 2 MSE |')
    print('|---|---|---|---|---|')
    for name, table2, runs in results:
        ratio = ratios(runs)
        table2_text = f'{table2:.4g}' if table2 is not None else '(simulation only)'
        print(f'| {name} | {ratio["true_mse_ratio"]:.3f} | {ratio["pulse_rate_tv_ratio"]:.3f} | '
              f'{runs[MODES[1]].summary["mse_m2"]:.3g} | {table2_text} |')


if __name__ == '__main__':
    main()
