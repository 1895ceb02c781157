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
Both controllers with the model gain off, as Markdown: dmc mode learns it, paper mode not.

    .venv/bin/python benchmarks/model_error.py [--noise 0.002] [--seed 7] [--fixed]

Each run x model gain (x0.5, x1, x1.25, x2 the plant's, set as ``dmc_controller.model_gain``:
the model alone is wrong, the winch's cable count and safety layer are right), and a drum whose
payout per pulse drifts over the cast (when ``sim_plant`` has drum settings): paper and dmc
true MSE, their ratio, the pulse-rate total-variation ratio, and dmc's final model gain.
``--fixed`` turns the online estimate off (``gain_estimation: false``), for comparison.
"""

import argparse
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tether_mpc.core.plant import PlantSettings  # noqa: E402
from tether_mpc.io.params import collect_parameters  # noqa: E402
from tether_mpc.io.params import config_dir  # noqa: E402
from tether_mpc.io.params import load_cast  # noqa: E402
from tether_mpc.io.params import node_settings  # noqa: E402
from tether_mpc.tools.compare import compare  # noqa: E402
from tether_mpc.tools.compare import ratios  # noqa: E402

RUNS = (
    ('tank test 1', 'casts/tank.yaml', 'tank.yaml'),
    ('tank test 2', 'casts/tank.yaml', 'tank_current.yaml'),
    ('tank test 3', 'casts/tank.yaml', 'tank_displacement.yaml'),
    ('bench shallow', 'casts/shallow.yaml', 'bench.yaml'),
)
FACTORS = (0.5, 1.0, 1.25, 2.0)
# A drum whose payout per pulse falls by a third over each cast (+-15 % about its middle) as
# its layers empty: max / min radius over the cast's payout 1.36 (tank, 0.5 m) and 1.35 (bench,
# 5 m). The plant's gain is the payout per pulse at the start (full drum); the model's too.
DRUMS = {
    'tank': ['sim_plant.drum_core_diameter=0.03', 'sim_plant.drum_cable_diameter=0.003',
             'sim_plant.drum_width=0.01', 'sim_plant.cable_length=0.75'],
    'bench': ['sim_plant.drum_core_diameter=0.02', 'sim_plant.drum_cable_diameter=0.002',
              'sim_plant.drum_width=0.03', 'sim_plant.cable_length=10.0'],
}


def rows(noise, seed, fixed):
    """Yield ``(run, model, runs)`` for every run and model gain."""
    folder = config_dir()
    has_drum = 'drum_core_diameter' in PlantSettings.specs()
    for name, cast, params in RUNS:
        base = [f'sim_plant.noise_std={noise}'] + (
            ['dmc_controller.gain_estimation=false'] if fixed else [])
        plant_gain = node_settings(collect_parameters([folder / params]),
                                   'sim_plant')[PlantSettings].gain
        variants = [(f'x{f:g}', [f'dmc_controller.model_gain={plant_gain * f:.6g}'])
                    for f in FACTORS]
        if has_drum:
            variants.append(('drum drift', DRUMS['bench' if 'bench' in params else 'tank']))
        for label, sets in variants:
            parameters = collect_parameters([folder / params], base + sets)
            yield name, label, compare(load_cast(folder / cast), parameters, seed)


def main(argv=None):
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--noise', type=float, default=0.002, help='sensor noise, m')
    parser.add_argument('--seed', type=int, default=7)
    parser.add_argument('--fixed', action='store_true', help='no online gain estimate')
    args = parser.parse_args(argv)
    print(f'Sensor noise {args.noise:g} m, seed {args.seed}'
          f'{", online estimate off" if args.fixed else ""}.\n')
    print('| run | model gain | paper true MSE | dmc true MSE | MSE dmc / paper | '
          'TV dmc / paper | dmc final model gain, m/pulse |')
    print('|---|---|---|---|---|---|---|')
    for name, label, runs in rows(args.noise, args.seed, args.fixed):
        ratio = ratios(runs)
        paper, ours = runs['paper'].summary, runs['dmc'].summary
        print(f'| {name} | {label} | {paper["true_mse_m2"]:.3g} | {ours["true_mse_m2"]:.3g} | '
              f'{ratio["true_mse_ratio"]:.3f} | {ratio["pulse_rate_tv_ratio"]:.3f} | '
              f'{ours["final_model_gain"]:.4g} |')


if __name__ == '__main__':
    main()
