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


"""Rounding-level spread of the shipped runs' figures (tools/spread.py; no ROS)."""

import pytest

from tether_mpc.core.dmc import DMC
from tether_mpc.core.dmc import PAPER
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import config_dir
from tether_mpc.tools.compare import SHIPPED_RUNS
from tether_mpc.tools.spread import band
from tether_mpc.tools.spread import main
from tether_mpc.tools.spread import nudged
from tether_mpc.tools.spread import nudges
from tether_mpc.tools.spread import relative_spread
from tether_mpc.tools.spread import shipped_ensembles


def test_nudges_alternate_around_the_unmoved_run():
    assert nudges(1) == [0]
    assert nudges(6) == [0, 1, -1, 2, -2, 3]
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match='count'):
            nudges(bad)


def test_a_nudge_moves_the_resolved_model_gain_by_the_rounding_step_only():
    parameters = collect_parameters([config_dir() / 'tank.yaml'])
    moved = nudged(parameters, -3)
    assert moved['dmc_controller']['model_gain'] == pytest.approx(1e-4 * (1 - 3e-12), rel=1e-15)
    assert moved['dmc_controller']['model_gain'] != 1e-4
    assert 'dmc_controller' not in parameters  # the caller's mapping is left as it was
    assert nudged(parameters, 0) is parameters
    stated = collect_parameters([], ['dmc_controller.model_gain=2e-4'])
    assert nudged(stated, 1)['dmc_controller']['model_gain'] == pytest.approx(2e-4 * (1 + 1e-12))


def test_band_and_spread():
    figures = band([3.0, 1.0, 2.0])
    assert figures == {'min': 1.0, 'median': 2.0, 'max': 3.0, 'mean': 2.0, 'std': 1.0}
    assert relative_spread(figures) == 1.0
    assert relative_spread(band([0.0, 0.0])) == 0.0
    assert band([5.0])['std'] == 0.0
    with pytest.raises(ValueError):
        band([])


@pytest.mark.parametrize('name', [run[0] for run in SHIPPED_RUNS])
def test_dmc_figures_do_not_move_with_rounding_so_they_are_pinned_as_one_run(name):
    *_, figures = next(shipped_ensembles(count=1, names=[name], dmc_count=3))
    for key, moved in figures[DMC].items():
        assert relative_spread(moved) < 1e-8, key


def test_the_papers_figure_on_tank_test_3_is_a_draw_from_a_band():
    # Why the paper's figures are averaged: nine runs nudged at 1e-12 spread its true MSE by
    # more than a tenth (81 runs: 6 % standard deviation, docs/benchmarks.md).
    *_, figures = next(shipped_ensembles(count=9, names=['tank test 3, displacements']))
    assert relative_spread(figures[PAPER]['true_mse_m2']) > 0.1


def test_cli_prints_the_bands_and_refuses_an_unknown_run(capsys):
    assert main(['--count', '2', '--run', 'tank test 1, no disturbance']) == 0
    out = capsys.readouterr().out
    assert 'tank test 1, no disturbance' in out and 'ratio to mean' in out
    assert main(['--run', 'no such run']) == 2
    assert "unknown run 'no such run'" in capsys.readouterr().err
    assert main(['--count', '0']) == 2
