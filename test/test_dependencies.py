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
Every import of the package and its tests is declared in package.xml, with the right kind.

The imports are read from the sources (ast, every ``import`` wherever it is, also inside a
function); each maps to its rosdep key (``ROSDEP_KEYS`` where the names differ, else the import
name: the ROS packages) or is one of the ``PIP_ONLY`` (no rosdep key: pinned in a requirements
file). The package's imports (``tether_mpc/``, ``launch/``) are ``exec_depend``s; those of the
tests only, ``test_depend``s; setup.py's, ``buildtool_depend``s. The README's table states the
same mapping.
"""

import ast
from pathlib import Path
import re
import sys

from catkin_pkg.package import parse_package
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_SOURCES = ('tether_mpc', 'launch')
TEST_SOURCES = ('test',)
# Import name -> rosdep key, where the two differ (the ROS packages' keys are their names).
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'serial': 'python3-serial',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'scipy': 'python3-scipy',
    'paho': 'python3-paho-mqtt',
    'pytest': 'python3-pytest',
    'catkin_pkg': 'python3-catkin-pkg',
    'setuptools': 'python3-setuptools',
    'aiohttp': 'python3-aiohttp',
}
# Imports without a rosdep key: pip installs the pin of the requirements file named.
PIP_ONLY = {
    'daqp': 'runtime.txt',
    'clarabel': 'runtime.txt',
    'rosbags': 'runtime.txt',
    'mcap': 'test.txt',
    'foxglove': 'runtime.txt',
    'selenium': 'test.txt',
}
# Where the distribution pip installs is not named as the module imported.
DISTRIBUTIONS = {'foxglove': 'foxglove-sdk'}
# Keys declared for what the package or its tests run rather than import.
RUN_NOT_IMPORTED = {
    'ros2launch': 'exec_depend',  # `ros2 launch tether_mpc buoy.launch.py`
    'mosquitto': 'test_depend',  # the real broker the shore tests start
    'python3-colcon-common-extensions': 'test_depend',  # test_colcon_build
}


def imports(folder):
    """Return ``{top-level module: [files]}`` of the third-party imports under ``folder``."""
    local = {'tether_mpc'} | {path.stem for path in (ROOT / 'test').glob('*.py')}
    found = {}
    paths = [folder] if folder.is_file() else sorted(folder.rglob('*.py'))
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top not in sys.stdlib_module_names and top not in local:
                    where = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
                    found.setdefault(top, set()).add(str(where))
    return {name: sorted(files) for name, files in found.items()}


def _imports_of(folders):
    found = {}
    for folder in folders:
        for name, files in imports(ROOT / folder).items():
            found.setdefault(name, []).extend(files)
    return found


def _declared():
    package = parse_package(str(ROOT / 'package.xml'))
    return {'exec_depend': {d.name for d in package.exec_depends},
            'test_depend': {d.name for d in package.test_depends},
            'buildtool_depend': {d.name for d in package.buildtool_depends},
            'build_depend': {d.name for d in package.build_depends}}


def _pinned(requirements):
    text = (ROOT / 'requirements' / requirements).read_text()
    return {match.lower() for match in re.findall(r'^([A-Za-z0-9_.-]+)==', text, re.M)}


def _distribution(name):
    return DISTRIBUTIONS.get(name, name)


def _keys(found):
    return {ROSDEP_KEYS.get(name, name) for name in found if name not in PIP_ONLY}


def test_the_import_scan_sees_imports_anywhere_and_leaves_out_stdlib_and_local(tmp_path):
    source = tmp_path / 'example.py'
    source.write_text('import os\nimport numpy.linalg\nfrom . import here\n'
                      'from tether_mpc.core import dmc\nimport test_bags\n\n\n'
                      'def later():\n    from rclpy.node import Node\n    import yaml, mcap\n')
    assert sorted(imports(source)) == ['mcap', 'numpy', 'rclpy', 'yaml']


def test_every_import_of_the_package_is_an_exec_depend_or_pinned_for_pip():
    found = _imports_of(PACKAGE_SOURCES)
    assert {'rclpy', 'numpy', 'daqp', 'rcl_interfaces'} <= set(found)  # the scan works
    declared = _declared()
    missing = {key: found_in for name, found_in in found.items()
               if (key := ROSDEP_KEYS.get(name, name)) not in declared['exec_depend']
               and PIP_ONLY.get(name) != 'runtime.txt'}
    assert not missing, f'imported by the package, not an exec_depend: {missing}'
    unpinned = sorted(name for name in found if name in PIP_ONLY
                      and _distribution(name) not in _pinned(PIP_ONLY[name]))
    assert not unpinned, f'pip-only, not pinned in requirements/: {unpinned}'


def test_every_import_of_the_tests_is_declared_and_test_only_ones_are_test_depends():
    package = _keys(_imports_of(PACKAGE_SOURCES))
    found = _imports_of(TEST_SOURCES)
    declared = _declared()
    missing = {name: files for name, files in found.items()
               if name not in PIP_ONLY and ROSDEP_KEYS.get(name, name) not in
               declared['test_depend'] | declared['exec_depend']}
    assert not missing, f'imported by the tests, declared nowhere: {missing}'
    # A test-only import is a test_depend, not an exec_depend the package does not need.
    wrong_kind = sorted(_keys(found) - package - declared['test_depend'])
    assert not wrong_kind, f'imported by the tests only, not test_depends: {wrong_kind}'
    unpinned = sorted(name for name in found if name in PIP_ONLY
                      and _distribution(name) not in _pinned('test.txt') | _pinned(PIP_ONLY[name]))
    assert not unpinned, f'pip-only, not pinned in requirements/: {unpinned}'


def test_nothing_is_declared_that_is_neither_imported_nor_run():
    package = _keys(_imports_of(PACKAGE_SOURCES))
    tests = _keys(_imports_of(TEST_SOURCES)) - package
    declared = _declared()
    run = {kind: {key for key, of in RUN_NOT_IMPORTED.items() if of == kind}
           for kind in ('exec_depend', 'test_depend')}
    assert declared['exec_depend'] == package | run['exec_depend']
    assert declared['test_depend'] == tests | run['test_depend']
    assert declared['buildtool_depend'] == _keys(imports(ROOT / 'setup.py'))
    assert not declared['build_depend']


def test_the_readme_states_the_mapping_of_imports_to_keys_and_pins():
    readme = (ROOT / 'README.md').read_text()
    for name, key in ROSDEP_KEYS.items():
        assert f'| `{name}` | `{key}`' in readme, name
    for name, requirements in PIP_ONLY.items():
        assert re.search(rf'\| `{name}` \| pip: `requirements/{requirements}`', readme), name


@pytest.mark.parametrize('name', sorted(PIP_ONLY))
def test_a_pip_only_dependency_is_pinned_where_the_table_says(name):
    assert _distribution(name) in _pinned(PIP_ONLY[name])
