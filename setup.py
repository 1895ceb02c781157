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

from glob import glob

from setuptools import find_packages
from setuptools import setup

package_name = 'tether_mpc'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['schemas/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/casts', glob('config/casts/*.yaml')),
        ('share/' + package_name + '/config/missions', glob('config/missions/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/schemas', glob('tether_mpc/schemas/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='tether_mpc maintainers',
    maintainer_email='maintainers@tether-mpc.invalid',
    description='DMC depth control of a buoy winch with a tethered sensor payload.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sim = tether_mpc.tools.sim:main',
            'yardstick = tether_mpc.tools.yardstick:main',
            'depth_sensor = tether_mpc.nodes.depth_sensor:main',
            'trajectory_publisher = tether_mpc.nodes.trajectory_publisher:main',
            'dmc_controller = tether_mpc.nodes.dmc_controller:main',
            'stepper_pfm = tether_mpc.nodes.stepper_pfm:main',
            'sim_plant = tether_mpc.nodes.sim_plant:main',
            'cast_monitor = tether_mpc.nodes.cast_monitor:main',
            'winch_command = tether_mpc.nodes.winch_command:main',
            'recorder = tether_mpc.nodes.recorder:main',
            'player = tether_mpc.nodes.player:main',
            'open_loop = tether_mpc.nodes.open_loop:main',
            'buoy = tether_mpc.nodes.buoy:main',
            'shore_link = tether_mpc.nodes.shore_link:main',
            'foxglove_bridge = tether_mpc.nodes.foxglove_bridge:main',
            'mission = tether_mpc.nodes.mission:main',
            'shore = tether_mpc.tools.shore:main',
        ],
    },
)
