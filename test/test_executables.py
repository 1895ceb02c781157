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

"""The harness finds the package's executables as ``ros2 run`` does: the ament index first."""

import os
from pathlib import Path
import sys

import pytest
from tether_mpc.stack import ament_prefix
from tether_mpc.stack import executable
from tether_mpc.stack import executables_folder

VENV_LIB = Path(sys.prefix) / 'lib' / 'tether_mpc'


def _install_prefix(root, names=('sim_plant', 'stepper_pfm'), marker=True):
    """Lay out what colcon installs for the package under ``root``: marker and executables."""
    if marker:
        index = root / 'share' / 'ament_index' / 'resource_index' / 'packages'
        index.mkdir(parents=True)
        (index / 'tether_mpc').write_text('')
    lib = root / 'lib' / 'tether_mpc'
    lib.mkdir(parents=True)
    for name in names:
        (lib / name).write_text('#!/bin/sh\n')
        (lib / name).chmod(0o755)
    return root


def test_a_colcon_install_prefix_in_the_ament_index_is_where_the_executables_are(tmp_path):
    prefix = _install_prefix(tmp_path / 'install' / 'tether_mpc')
    # Another package's prefix first (no marker of ours), as a sourced workspace has.
    other = tmp_path / 'install' / 'other'
    (other / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    environ = {'AMENT_PREFIX_PATH': os.pathsep.join([str(other), str(prefix)])}
    assert ament_prefix(environ) == prefix
    assert executables_folder(environ) == prefix / 'lib' / 'tether_mpc'
    assert executable('sim_plant', environ) == str(prefix / 'lib' / 'tether_mpc' / 'sim_plant')


def test_the_process_environment_is_read_with_ament_index_python_where_it_is_installed(
        tmp_path, monkeypatch):
    prefix = _install_prefix(tmp_path / 'install' / 'tether_mpc')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    assert executable('stepper_pfm') == str(prefix / 'lib' / 'tether_mpc' / 'stepper_pfm')
    try:
        from ament_index_python.packages import get_package_prefix
    except ImportError:
        return  # the AMENT_PREFIX_PATH reading above was the lookup
    assert Path(get_package_prefix('tether_mpc')) == ament_prefix() == prefix


def test_the_first_prefix_that_has_the_package_wins_as_in_the_ament_index(tmp_path):
    overlay = _install_prefix(tmp_path / 'overlay', names=('sim_plant',))
    underlay = _install_prefix(tmp_path / 'underlay')
    environ = {'AMENT_PREFIX_PATH': os.pathsep.join([str(overlay), str(underlay)])}
    assert executable('sim_plant', environ) == str(overlay / 'lib' / 'tether_mpc' / 'sim_plant')
    # As `ros2 run` does: the package's prefix is the overlay's, whatever it lacks.
    with pytest.raises(FileNotFoundError, match='no executable stepper_pfm in .*overlay'):
        executable('stepper_pfm', environ)


def test_without_the_package_in_the_index_the_environment_s_own_executables_are_used(
        tmp_path):
    # A prefix with executables but no marker is not the package's (a stray folder).
    stray = _install_prefix(tmp_path / 'stray', marker=False)
    for environ in ({}, {'AMENT_PREFIX_PATH': ''}, {'AMENT_PREFIX_PATH': str(stray)}):
        assert ament_prefix(environ) is None
        assert executables_folder(environ) == VENV_LIB
    if (VENV_LIB / 'sim_plant').is_file():  # scripts/test.sh's .venv (pip install -e .)
        assert executable('sim_plant', {}) == str(VENV_LIB / 'sim_plant')
    with pytest.raises(FileNotFoundError, match='no executable no_such_node in'):
        executable('no_such_node', {})
