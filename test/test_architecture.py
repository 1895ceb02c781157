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
