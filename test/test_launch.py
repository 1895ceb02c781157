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
launch/buoy.launch.py starts the stack a depth command moves; Ctrl-C stops the motor first.

Where ``launch`` and ``launch_ros`` are importable (a ROS 2 install; they are not on PyPI, so
not in the project's .venv nor in CI): skipped, saying so, elsewhere. By hand: the README's
"On a real ROS 2 Jazzy install".
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys

import pytest

# launch.launch_service, not launch: the repository's own launch/ folder imports as an empty
# namespace package from the repository's root.
pytest.importorskip('launch.launch_service', reason='launch (ROS 2) is not installed: not on '
                    'PyPI; the launch file is tested by hand where it is (README)')
pytest.importorskip('launch_ros', reason='launch_ros (ROS 2) is not installed: not on PyPI')

from std_msgs.msg import Float64  # noqa: E402 (after the skip)
from tether_mpc.nodes.qos import COMMAND_QOS  # noqa: E402
from tether_mpc.nodes.qos import SENSOR_QOS  # noqa: E402
from tether_mpc.stack import AMENT_MARKER  # noqa: E402
from tether_mpc.stack import ament_prefix  # noqa: E402
from tether_mpc.stack import executables_folder  # noqa: E402
from tether_mpc.stack import last  # noqa: E402
from tether_mpc.stack import NODES  # noqa: E402
from tether_mpc.stack import Probe  # noqa: E402
from tether_mpc.stack import processes_of  # noqa: E402
from tether_mpc.stack import ros_env  # noqa: E402

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / 'launch' / 'buoy.launch.py'
# `ros2 launch FILE name:=value ...`, without needing ros2cli: launch's own service, interactive
# as in a terminal (Ctrl-C reaches the foreground process group; launch sends no SIGINT).
RUNNER = """
import sys
from launch import LaunchService
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
service = LaunchService(argv=sys.argv[2:])
service.include_launch_description(IncludeLaunchDescription(
    PythonLaunchDescriptionSource(sys.argv[1]),
    launch_arguments=[argument.split(':=', 1) for argument in sys.argv[2:]]))
sys.exit(service.run())
"""


def _launch_env(tmp_path):
    """Return the test's environment, the package in the ament index (a sourced install)."""
    env = ros_env()
    if ament_prefix() is None:
        # The .venv's editable install has no ament index entry: a prefix that has one, whose
        # lib/tether_mpc is the executables this run uses.
        prefix = tmp_path / 'prefix'
        (prefix / AMENT_MARKER).parent.mkdir(parents=True)
        (prefix / AMENT_MARKER).write_text('')
        (prefix / 'lib').mkdir()
        (prefix / 'lib' / 'tether_mpc').symlink_to(executables_folder())
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(
            [str(prefix)] + [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p])
    env['ROS_HOME'] = str(tmp_path / 'ros_home')
    return env


def _finished(log):
    """Return the process names of launch's "process has finished" lines, in order."""
    return re.findall(r'\[INFO\] \[([a-z_]+)-\d+\]: process has finished', log)


@pytest.mark.parametrize('one_process', [False, True], ids=['processes', 'one_process'])
def test_the_launch_file_starts_a_stack_a_depth_command_moves_and_ctrl_c_stops_motor_first(
        stacks, tmp_path, one_process):
    out = tmp_path / 'buoy'
    log = open(tmp_path / 'launch.log', 'w')
    launch = subprocess.Popen(
        [sys.executable, '-c', RUNNER, str(LAUNCH_FILE), 'namespace:=launch_test',
         f'out:={out}', f'params:={ROOT / "config" / "bench.yaml"}',
         f'one_process:={str(one_process).lower()}'],
        stdout=log, stderr=subprocess.STDOUT, env=_launch_env(tmp_path),
        start_new_session=True)
    log.close()
    stacks.append(launch)
    probe = Probe('/launch_test')
    stacks.append(probe)
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    text = (tmp_path / 'launch.log').read_text
    assert probe.wait_for_subscriber(command, timeout=60.0), text()
    assert probe.spin_until(lambda: true_depth, 30.0), text()
    probe.spin_for(0.5)  # the planner has heard the depth
    command.publish(Float64(data=1.5))
    assert probe.spin_until(lambda: abs(last(true_depth, 0.0) - 1.5) < 0.1, 60.0), \
        (last(true_depth), text())
    # The same parameter file as start_buoy.sh's, under out: one bag per cast there.
    params = (out / 'params.yaml').read_text()
    assert f'output: {out / "bags"}' in params and 'split: cast' in params
    assert str(out / 'state') in params
    # Ctrl-C in a terminal: SIGINT to the foreground process group (launch and the stepper;
    # the other nodes run in sessions of their own and are stopped once the motor is).
    os.killpg(launch.pid, signal.SIGINT)
    assert launch.wait(timeout=60) == 0, text()
    finished = _finished(text())
    winch = ['buoy'] if one_process else list(NODES)
    assert sorted(finished) == sorted(['recorder', 'mission', *winch]), text()
    assert finished[0] == ('buoy' if one_process else 'stepper_pfm'), finished
    assert finished[-1] == 'recorder', finished
    assert re.search(r'\[launch_test\.stepper_pfm\]: motor stopped', text()), text()
    assert not processes_of(out), text()
    assert list((out / 'bags').glob('*/*-plan1')), 'no bag of the cast'
