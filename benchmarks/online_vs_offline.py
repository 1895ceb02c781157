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
Every shipped run on the running ROS 2 stack and offline, both controllers: how close they agree.

Usage::

    python benchmarks/online_vs_offline.py [--modes dmc paper] [--runs deep tank ...] [--out DIR]

Runs ``scripts/run_cast.sh`` for each run and mode (real time: about 7 minutes for all) and the
offline simulator with the same files, and prints a Markdown table of measured-depth MSE, true
RMSE, pulses and pulse-rate variation side by side (``--runs``: only the runs whose name holds
one of these words, e.g. ``deep``). Sets ROS_AUTOMATIC_DISCOVERY_RANGE to
LOCALHOST and a ROS_DOMAIN_ID of its own.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # never onto the network
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tether_mpc.io.params import collect_parameters  # noqa: E402
from tether_mpc.io.params import config_dir  # noqa: E402
from tether_mpc.io.params import load_cast  # noqa: E402
from tether_mpc.tools.compare import SHIPPED_RUNS  # noqa: E402
from tether_mpc.tools.sim import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIGURES = (('mse_m2', '.2e'), ('rmse_m', '.4f'), ('pulses', '.0f'), ('pulse_rate_tv_hz', '.0f'))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--modes', nargs='+', default=['dmc', 'paper'])
    parser.add_argument('--runs', nargs='+', default=[], metavar='WORD',
                        help='only the runs whose name holds one of these words (default: all)')
    parser.add_argument('--out', help='keep the run folders here')
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix='online_vs_offline_'))
    folder = config_dir()
    header = ' | '.join(f'{name} online / offline' for name, _ in FIGURES)
    print(f'| run | controller | {header} |')
    print('|---|---|' + '---|' * len(FIGURES))
    for name, cast, params, _ in SHIPPED_RUNS:
        if args.runs and not any(word in name for word in args.runs):
            continue
        for mode in args.modes:
            run_dir = out / f'{Path(params).stem}_{Path(cast).stem}_{mode}'
            result = subprocess.run(
                ['bash', str(ROOT / 'scripts' / 'run_cast.sh'), '--quiet', '--cast',
                 str(folder / cast), '--params', str(folder / params), '--set',
                 f'dmc_controller.mode={mode}', '--out', str(run_dir)],
                capture_output=True, text=True)
            if result.returncode != 0:
                print(f'| {name} | {mode} | failed: see {run_dir} |', flush=True)
                continue
            online = json.loads((run_dir / 'summary.json').read_text())
            offline = simulate(load_cast(folder / cast), collect_parameters([folder / params]),
                               controller=mode).summary
            cells = ' | '.join(f'{online[key]:{fmt}} / {offline[key]:{fmt}}'
                               for key, fmt in FIGURES)
            print(f'| {name} | {mode} | {cells} |', flush=True)


if __name__ == '__main__':
    main()
