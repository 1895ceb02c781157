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
The sea casts (issue 15) as Markdown: heave compensation against paper mode and pressure alone.

    .venv/bin/python benchmarks/sea_state.py [--seeds 1 2 3] [--plot docs/sea_moderate.png]

The shallow cast (config/casts/shallow.yaml) on the bench winch (config/bench.yaml) in a calm,
a moderate (Hs 0.5 m, Tp 6 s) and a rough (Hs 1.0 m, Tp 8 s) sea (config/sea_*.yaml), offline
and seeded: ``paper`` mode, ``dmc`` without an IMU (pressure alone) and ``dmc`` with the buoy
IMU and heave compensation. Hold scores are against the true depth below the mean surface;
the heave column is what a winch holding its cable still would leave over the same holds. The
targets: with the IMU, the hold RMS at most 0.1x paper mode's (moderate) and 0.2x (rough);
pulse rate within the limit; no stall tripped. ``--seeds`` repeats them over swell seeds
(``sim_plant.wave_seed``) to show the spread; the first seed is the one pinned by
test/test_sim.py.
"""

import argparse
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tether_mpc.io.params import collect_parameters  # noqa: E402
from tether_mpc.io.params import config_dir  # noqa: E402
from tether_mpc.io.params import load_cast  # noqa: E402
from tether_mpc.tools.sim import simulate  # noqa: E402

SEAS = (('calm', None), ('moderate', 0.1), ('rough', 0.2))
VARIANTS = (('paper', 'paper', []), ('dmc, pressure alone', 'dmc', ['sim_plant.imu_period=0.0']),
            ('dmc, IMU compensation', 'dmc', []))


def run(sea, controller, sets):
    folder = config_dir()
    parameters = collect_parameters([folder / 'bench.yaml', folder / f'sea_{sea}.yaml'], sets)
    return simulate(load_cast(folder / 'casts' / 'shallow.yaml'), parameters, controller)


def table(seeds):
    lines = ['| sea | wave seed | run | hold RMS (mm) | hold heave RMS (mm) | heave reduction '
             '| x paper | max rate (Hz) | at limit (s) | stall trips | target |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    met = True
    for sea, target in SEAS:
        for seed in (seeds if target is not None else seeds[:1]):
            runs = {}
            for label, controller, sets in VARIANTS:
                runs[label] = run(sea, controller, sets + [f'sim_plant.wave_seed={seed}'])
            paper = runs['paper'].summary['hold_rmse_m']
            for label, result in runs.items():
                s = result.summary
                stalls = sum('stall' in reason for _, reason in result.safety_holds)
                ratio = s['hold_rmse_m'] / paper
                verdict = ''
                if label == 'dmc, IMU compensation' and target is not None:
                    ok = (ratio <= target and stalls == 0
                          and s['max_abs_pulse_rate_hz'] <= result.max_pulse_rate)
                    verdict = f'<= {target:g}x: {"met" if ok else "NOT met"}'
                    met = met and (ok or seed != seeds[0])
                heave = s.get('hold_heave_rms_m', 0.0)
                reduction = s.get('hold_heave_reduction')
                lines.append(
                    f'| {sea} | {seed} | {label} | {1e3 * s["hold_rmse_m"]:.1f} | '
                    f'{1e3 * heave:.1f} | '
                    f'{"-" if reduction is None else f"{100 * reduction:.0f} %"} | '
                    f'{ratio:.3f} | {s["max_abs_pulse_rate_hz"]:.0f} | '
                    f'{s["time_at_limit_s"]:.2f} | {stalls} | {verdict} |')
    return '\n'.join(lines), met


def plot(path):
    """
    Write the README's figure: the moderate sea, paper, pressure alone, compensated.

    In the style of tether_mpc/tools/plotting.py: depth above (drawn down), the error below it
    and the pulse rate at the bottom; holds shaded.
    """
    from tether_mpc.tools.plotting import plot_runs
    runs = [(label, run('moderate', controller, sets)) for label, controller, sets in VARIANTS]
    first = runs[0][1]
    plot_runs(runs, path, title='shallow cast, moderate sea (Hs 0.5 m, Tp 6 s), bench winch',
              error_panel=True, measured=False, error_limit=300.0,
              reference=('a winch holding still (setpoint - heave)',
                         first.setpoint - first.heave),
              depth_label='depth below mean surface (m)')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--seeds', type=int, nargs='+', default=[1, 2, 3],
                        help='swell seeds (the first is the pinned one)')
    parser.add_argument('--plot', metavar='FILE.png', help='also write the figure')
    args = parser.parse_args(argv)
    text, met = table(args.seeds)
    print(text)
    print()
    print(f'targets on the pinned seed ({args.seeds[0]}): {"met" if met else "NOT met"}')
    if args.plot:
        plot(args.plot)
        print(f'figure: {args.plot}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
