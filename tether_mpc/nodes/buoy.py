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
``buoy``: one buoy's five nodes in one process, on one executor (for small computers).

Runs stepper_pfm, sim_plant, depth_sensor, dmc_controller and trajectory_publisher as the
separate executables do: the same topics, parameters (one ``--params-file`` with per-node
sections serves both ways), log lines (each under its node's name), per-node name lock,
``use_sim_time`` refusal and exit statuses (0 after Ctrl-C or SIGTERM, 2 when a node cannot
start). On a stop the motor stops first: stepper_pfm is made first and stopped first.
``--no-sim-plant`` leaves the simulated plant out (real or emulated boards on the serial
ports).
"""

import sys

from rclpy.utilities import remove_ros_args

from .depth_sensor import DepthSensorNode
from .dmc_controller import DmcControllerNode
from .process import run_nodes
from .sim_plant import SimPlantNode
from .stepper_pfm import StepperPfmNode
from .trajectory_publisher import TrajectoryPublisherNode

# Made in this order and stopped in this order: the motor's driver first.
BUOY_NODES = (StepperPfmNode, SimPlantNode, DepthSensorNode, DmcControllerNode,
              TrajectoryPublisherNode)
NO_SIM_PLANT = '--no-sim-plant'

USAGE = f"""\
usage: ros2 run tether_mpc buoy [{NO_SIM_PLANT}] [--ros-args -p NAME:=VALUE \
| --params-file FILE | -r __ns:=/NAMESPACE ...]

{__doc__.strip()}

Each node's parameters: ros2 run tether_mpc NODE --help."""


def main(args=None):
    """Entry point of ``ros2 run tether_mpc buoy``; returns the exit status."""
    argv = list(sys.argv if args is None else args)
    extra = remove_ros_args(argv)[1:]
    if set(extra) & {'-h', '--help'}:
        print(USAGE)
        return 0
    unknown = [word for word in extra if word != NO_SIM_PLANT]
    if unknown:
        print(f'buoy: unknown argument(s) {" ".join(unknown)} (parameters go after '
              '--ros-args; see --help)', file=sys.stderr)
        return 2
    nodes = [cls for cls in BUOY_NODES if not (NO_SIM_PLANT in extra and cls is SimPlantNode)]
    return run_nodes(nodes, [word for word in argv if word != NO_SIM_PLANT])
