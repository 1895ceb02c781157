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


"""The package builds with colcon into a workspace as on a real ROS 2 Jazzy install."""

import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
from xml.etree import ElementTree

import pytest

ROOT = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).with_name('colcon')
# What `colcon test` runs from the workspace: nodes started from the install tree, one that
# refuses a parameter and one that answers --help (both ros-marked), and a fast test.
COLCON_TESTS = ('use_sim_time_at_start or answer_help_and_refuse or '
                'first_prefix_that_has_the_package')


# slow: a whole colcon build; ros: it also starts a node (stepper_pfm) from the install tree.
@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.skipif(not COLCON.exists(), reason='colcon is installed by scripts/test.sh')
def test_colcon_build_installs_executables_and_the_ament_index_marker(tmp_path):
    source = tmp_path / 'src' / 'tether_mpc'
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'out', 'build', 'install', 'log', '__pycache__', '*.egg-info'))
    env = dict(os.environ, PATH=f'{COLCON.parent}{os.pathsep}{os.environ["PATH"]}')
    result = subprocess.run(
        [str(COLCON), 'build', '--base-paths', 'src', '--event-handlers', 'console_direct-'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    install = tmp_path / 'install' / 'tether_mpc'
    # Every console script setup.py declares (`name = module:function`).
    scripts = re.findall(r"'(\w+) = tether_mpc\.[\w.]+:\w+'", (ROOT / 'setup.py').read_text())
    assert {'sim', 'buoy', 'stepper_pfm', 'shore_link', 'yardstick', 'mission'} <= set(scripts)
    for name in scripts:
        installed = install / 'lib' / 'tether_mpc' / name
        assert installed.is_file() and os.access(installed, os.X_OK), name
    executable = install / 'lib' / 'tether_mpc' / 'sim'

    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages' /
            'tether_mpc').is_file()
    assert (install / 'share' / 'tether_mpc' / 'package.xml').is_file()
    assert (install / 'share' / 'tether_mpc' / 'config' / 'casts' / 'tank.yaml').is_file()
    assert (install / 'share' / 'tether_mpc' / 'launch' / 'buoy.launch.py').is_file()
    assert (install / 'share' / 'tether_mpc' / 'schemas' / 'cast_state.json').is_file()
    # The installed executable runs from the install tree, config found under share/.
    site = next(install.glob('lib/python3*/site-packages'))
    assert (site / 'tether_mpc' / 'schemas' / 'hold_event.json').is_file()  # package data
    run = subprocess.run(
        [sys.executable, str(executable), '--cast',
         str(install / 'share/tether_mpc/config/casts/tank.yaml'), '--json'],
        env=dict(env, PYTHONPATH=str(site)), capture_output=True, text=True, timeout=120,
        cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert '"true_mse_m2"' in run.stdout
    # A node from the install tree: it starts, reads its parameters and refuses a bad one.
    node = subprocess.run(
        [sys.executable, str(install / 'lib' / 'tether_mpc' / 'stepper_pfm'), '--ros-args',
         '-p', 'command_timeout:=0.0'],
        env=dict(env, PYTHONPATH=str(site)), capture_output=True, text=True, timeout=60,
        cwd=tmp_path)
    assert node.returncode == 2 and 'command_timeout' in node.stderr, node.stderr

    # `colcon test` from the workspace, as a ROS user runs it (a few `ros`-marked tests: the
    # whole suite is run by hand): the harness finds the executables in the install tree by
    # the ament index, not in a .venv.
    installed = dict(env, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(install))
    found = subprocess.run(
        [sys.executable, '-c', 'from tether_mpc.stack import executable; '
         'print(executable("sim_plant"))'],
        env=installed, capture_output=True, text=True, timeout=60, cwd=source)
    assert found.stdout.strip() == str(install / 'lib' / 'tether_mpc' / 'sim_plant'), \
        found.stdout + found.stderr
    tested = subprocess.run(
        [str(COLCON), 'test', '--base-paths', 'src', '--event-handlers', 'console_direct-',
         '--pytest-args', '-k', COLCON_TESTS],
        cwd=tmp_path, env=installed, capture_output=True, text=True, timeout=600)
    assert tested.returncode == 0, tested.stdout + tested.stderr
    counted = subprocess.run([str(COLCON), 'test-result', '--test-result-base', 'build'],
                             cwd=tmp_path, env=installed, capture_output=True, text=True,
                             timeout=60)
    assert counted.returncode == 0, counted.stdout + counted.stderr
    assert re.search(r'Summary: \d+ tests, 0 errors, 0 failures', counted.stdout), counted.stdout
    # The three ran (a module skipped without an optional dependency, test_launch, may add a
    # skip).
    ran = {case.get('name') for case in ElementTree.parse(
        tmp_path / 'build' / 'tether_mpc' / 'pytest.xml').getroot().iter('testcase')
        if not any(child.tag in ('skipped', 'failure', 'error') for child in case)}
    assert {'test_use_sim_time_at_start_is_refused_with_a_reason',
            'test_node_executables_answer_help_and_refuse_stray_arguments',
            'test_the_first_prefix_that_has_the_package_wins_as_in_the_ament_index'} <= ran, ran
