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
package.xml is well formed and a valid format-3 manifest.

On a ROS 2 install this is ament_xmllint's check. Its package is not on PyPI, so where it is
missing package.xml is parsed as XML and then by catkin_pkg, which validates a format-3
manifest the way colcon reads it.
"""

from pathlib import Path
from xml.etree import ElementTree

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.linter
@pytest.mark.xmllint
def test_xmllint():
    try:
        from ament_xmllint.main import main
    except ImportError:
        from catkin_pkg.package import parse_package
        root = ElementTree.parse(ROOT / 'package.xml').getroot()
        assert root.tag == 'package' and root.get('format') == '3'
        package = parse_package(str(ROOT / 'package.xml'))
        package.validate()
        assert package.name == 'tether_mpc'
        assert package.get_build_type() == 'ament_python'
        exec_depends = {d.name for d in package.exec_depends}
        assert {'rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'python3-numpy',
                'python3-serial'} <= exec_depends
    else:
        rc = main(argv=[])
        assert rc == 0, 'Found errors'
