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


"""The package's architecture: the core stays free of ROS."""

import ast
from pathlib import Path


def test_the_core_never_imports_ros():
    core = Path(__file__).resolve().parents[1] / 'tether_mpc' / 'core'
    for path in core.glob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                root = name.split('.')[0]
                assert root not in {'rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs',
                                    'rosbags'}, f'{path.name} imports {name}'


PACKAGE = Path(__file__).resolve().parents[1] / 'tether_mpc'
# What each layer may import of the package (besides itself); the harness may import anything.
ALLOWED = {'core': set(), 'io': {'core'}, 'nodes': {'core', 'io'},
           'tools': {'core', 'io', 'nodes.qos', 'nodes.topics'}}


def _module(path):
    parts = list(path.relative_to(PACKAGE.parent).with_suffix('').parts)
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def package_imports(path):
    """Return the package modules ``path`` imports (anywhere in it, lazy imports included)."""
    here = _module(path).split('.')
    if path.name != '__init__.py':
        here = here[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.ImportFrom):
            base = here[:len(here) - node.level + 1] if node.level else []
            name = '.'.join(base + ([node.module] if node.module else []))
            found.add(name)
            found.update(f'{name}.{alias.name}' for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    modules = {_module(p) for p in PACKAGE.rglob('*.py')}
    return {name for name in found if name in modules and name != 'tether_mpc'}


def layer_violations(path, imports):
    """Return the imports of ``path`` that go against the layers."""
    layer = _module(path).split('.')[1] if '.' in _module(path) else None
    if layer not in ALLOWED:
        return []
    bad = []
    for name in sorted(imports):
        target = name.split('.', 1)[1] if '.' in name else ''
        if target.split('.')[0] == layer:
            continue
        if not any(target == allowed or target.startswith(allowed + '.')
                   for allowed in ALLOWED[layer]):
            bad.append(name)
    return bad


def test_every_layer_imports_only_the_layers_below_it():
    problems = {}
    for path in PACKAGE.rglob('*.py'):
        bad = layer_violations(path, package_imports(path))
        if bad:
            problems[_module(path)] = bad
    assert not problems, f'imports against the layers: {problems}'


def test_the_layer_check_catches_an_import_against_the_layers(tmp_path):
    # The scratch change the check must fail on: the core importing a tool.
    core = PACKAGE / 'core' / 'trajectory.py'
    imports = package_imports(core) | {'tether_mpc.tools.sim'}
    assert layer_violations(core, imports) == ['tether_mpc.tools.sim']
    node = PACKAGE / 'nodes' / 'recorder.py'
    assert layer_violations(node, package_imports(node) | {'tether_mpc.tools.report'}) == [
        'tether_mpc.tools.report']


def test_no_modules_of_the_package_import_each_other():
    # Lazy imports inside functions count too: they hid a cycle once (sim <-> plotting).
    graph = {_module(path): package_imports(path) for path in PACKAGE.rglob('*.py')}
    done, path = set(), []

    def visit(module):
        if module in path:
            cycle = path[path.index(module):] + [module]
            raise AssertionError('import cycle: ' + ' -> '.join(cycle))
        if module in done:
            return
        path.append(module)
        for target in graph.get(module, ()):
            if not module.startswith(target + '.'):  # a module's own packages are no cycle
                visit(target)
        path.pop()
        done.add(module)

    for module in sorted(graph):
        visit(module)
