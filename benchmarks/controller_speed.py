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
Controller per-step time and offline simulator speed. Prints figures; asserts nothing.

    .venv/bin/python benchmarks/controller_speed.py [--quick]

Per-step time is one ``DmcController.step`` (the QP when constraints are active), median and
99th percentile over repeated calls; constrained steps use a reference far past the limits so
that the pulse-rate and pulse-rate-change constraints are active. DAQP is compared with
quadprog on the same QPs (the solver choice in the README).
"""

import argparse
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tether_mpc.core import dmc  # noqa: E402
from tether_mpc.core.settings import WinchLimits  # noqa: E402
from tether_mpc.io.params import collect_parameters  # noqa: E402
from tether_mpc.io.params import config_dir  # noqa: E402
from tether_mpc.io.params import load_cast  # noqa: E402
from tether_mpc.tools.sim import simulate  # noqa: E402

LIMITS = WinchLimits(depth_per_pulse=1e-4)


def _time_calls(call, repeats):
    call()  # warm up
    samples = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        call()
        samples[i] = time.perf_counter() - start
    return np.median(samples) * 1e6, np.percentile(samples, 99) * 1e6


def step_times(horizon, moves, constrained, repeats):
    """Return (median, p99) of one controller step in microseconds."""
    settings = dmc.DmcSettings(prediction_horizon=horizon, control_horizon=moves)
    estimator, controller = dmc.build(settings, LIMITS, 0.0)
    estimate = estimator.estimate()
    # A 5 m step needs moves far past the limits; a 0.1 mm ramp needs none.
    reference = np.full(horizon, 5.0) if constrained else np.linspace(1e-7, 1e-4, horizon)
    figures = _time_calls(lambda: controller.step(estimate, reference), repeats)
    path = 'qp' if constrained else 'unconstrained'
    if controller.solves[path] != repeats + 1:
        raise RuntimeError(f'N={horizon} nu={moves}: expected every step on the {path} path, '
                           f'got {controller.solves}')
    return figures


def solver_comparison(horizon=200, moves=10, repeats=2000):
    """Time DAQP and quadprog on the same constrained QP; check they agree."""
    import daqp
    import quadprog
    settings = dmc.DmcSettings(prediction_horizon=horizon, control_horizon=moves)
    estimator, controller = dmc.build(settings, LIMITS, 0.0)
    error = np.linspace(0.05, 10.0, horizon) - estimator.estimate().prediction[1:]
    h, f = controller._hessian, -(controller._weighted_a @ error)
    c = controller._cumulative
    max_move = LIMITS.max_pulse_accel * settings.control_period
    upper = np.concatenate([np.full(moves, max_move), np.full(moves, LIMITS.max_pulse_rate)])
    constraints = np.vstack([np.eye(moves), c, -np.eye(moves), -c])
    bounds = np.concatenate([upper, upper])

    def with_daqp():
        return daqp.solve(h, f, c, upper, -upper)[0]

    def with_quadprog():
        return quadprog.solve_qp(h, -f, -constraints.T, -bounds)[0]

    agree = np.allclose(with_daqp(), with_quadprog(), atol=1e-6 * max_move)
    return {'daqp': _time_calls(with_daqp, repeats),
            'quadprog': _time_calls(with_quadprog, repeats), 'agree': agree}


def simulator_speed():
    """Return (cast seconds, wall seconds) of the deep cast in dmc and paper mode."""
    folder = config_dir()
    plan = load_cast(folder / 'casts/deep.yaml')
    parameters = collect_parameters([folder / 'bench.yaml'])
    figures = {}
    for mode in (dmc.DMC, dmc.PAPER):
        start = time.perf_counter()
        run = simulate(plan, parameters, controller=mode)
        figures[mode] = (run.summary['duration_s'], time.perf_counter() - start)
    return figures


def main():
    """Print the benchmark tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--quick', action='store_true', help='fewer repeats and sizes')
    args = parser.parse_args()
    repeats = 200 if args.quick else 2000
    horizons = (50, 200) if args.quick else (50, 100, 200, 500, 1000, 2000)
    control_horizons = (1, 10) if args.quick else (1, 5, 10, 20)
    print('DMC controller step, microseconds (median / p99)')
    print(f'{"N":>6} {"nu":>4} {"unconstrained":>22} {"constrained (QP)":>22}')
    for horizon in horizons:
        for moves in control_horizons:
            free = step_times(horizon, moves, False, repeats)
            bound = step_times(horizon, moves, True, repeats)
            print(f'{horizon:>6} {moves:>4} {free[0]:>10.1f} / {free[1]:>8.1f} '
                  f'{bound[0]:>10.1f} / {bound[1]:>8.1f}')
    solvers = solver_comparison(repeats=repeats)
    print('\nQP solver on the N=200, nu=10 constrained QP, microseconds (median / p99)')
    for name in ('daqp', 'quadprog'):
        print(f'  {name:9s} {solvers[name][0]:8.1f} / {solvers[name][1]:8.1f}')
    print(f'  solutions agree: {solvers["agree"]}')
    print('\nOffline simulator, deep cast (bench)')
    for mode, (cast_s, wall_s) in simulator_speed().items():
        print(f'  {mode:6s} {cast_s:6.1f} s of cast in {wall_s:6.3f} s: '
              f'{cast_s / wall_s:8.0f} x real time')


if __name__ == '__main__':
    main()
