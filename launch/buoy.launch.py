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
One buoy's stack as ``scripts/start_buoy.sh`` starts it: ``ros2 launch tether_mpc buoy.launch.py``.

The same nodes (the recorder, the five of ``tether_mpc.stack.NODES`` or the one-process
``buoy``, the mission node), the same parameter file (``OUT/params.yaml``, written by
``tether_mpc.tools.prepare`` from the defaults, ``params`` and the same settings the script
adds: one bag per cast under ``OUT/bags``, the state in ``OUT/state``, the hold files in
``OUT/data``) and the same namespace. The shell scripts stay the default way to run a buoy;
this is for a ROS install. Arguments (``name:=value``)::

    namespace     the buoy's namespace (default: none)
    params        parameter files, separated by spaces or commas, after the defaults
    out           the run folder (default $ROS_HOME/tether_mpc/buoys/<namespace or default>)
    one_process   true: the five nodes in one buoy process (small computers)
    sim_plant     false: no simulated plant, the boards on the ports the parameters set
    recorder      false: no recorder
    mission       false: no mission node
    mission_file  a mission the mission node runs from the start

On shutdown (Ctrl-C) the motor stops first: stepper_pfm (or buoy) is stopped first, every
other node is sent SIGINT only once it has exited, and the recorder last, so that it records
the stop. The other nodes run in sessions of their own, so the terminal's Ctrl-C reaches only
the stepper and ros2 launch. If a node of the winch exits, the launch shuts down (motor first);
the recorder or the mission node exiting leaves the winch running, as in the script.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.actions import EmitEvent
from launch.actions import LogInfo
from launch.actions import OpaqueFunction
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from tether_mpc.core.settings import SettingsError
from tether_mpc.core.trajectory import CastPlanError
from tether_mpc.stack import BUOY
from tether_mpc.stack import NO_SIM_PLANT
from tether_mpc.stack import NODES
from tether_mpc.tools.prepare import prepare

PACKAGE = 'tether_mpc'
STEPPER = 'stepper_pfm'
ARGUMENTS = {
    'namespace': ('', "the buoy's namespace"),
    'params': ('', 'parameter files after the defaults, separated by spaces or commas'),
    'out': ('', 'the run folder (default $ROS_HOME/tether_mpc/buoys/<namespace or default>)'),
    'one_process': ('false', 'true: the five nodes in one buoy process'),
    'sim_plant': ('true', 'false: no simulated plant (the boards, on their ports)'),
    'recorder': ('true', 'false: no recorder'),
    'mission': ('true', 'false: no mission node'),
    'mission_file': ('', 'a mission file the mission node runs from the start'),
}


class StoppedAfter(Node):
    """
    A node that, when the launch shuts down, is sent SIGINT only once ``first`` have exited.

    It overrides launch's ``ExecuteLocal._shutdown_process`` (the one step every shutdown of a
    process goes through): while any of ``first`` still runs, the step waits for their exits;
    then it runs as launch's own, SIGINT then SIGTERM and SIGKILL on its timeouts.
    """

    def __init__(self, first, **kwargs):
        super().__init__(**kwargs)
        self._first = first

    def _running_first(self):
        return [action for action in self._first
                if action.process_details is not None and action.return_code is None]

    def _shutdown_process(self, context, *, send_sigint):
        if self._running_first():
            context.register_event_handler(OnProcessExit(
                on_exit=lambda event, context: self._shutdown_process(context,
                                                                      send_sigint=True)))
            return None
        # Sent SIGINT whatever the shutdown's cause: in a session of its own, this node does
        # not get the terminal's Ctrl-C.
        return super()._shutdown_process(context, send_sigint=True)


def _text(value):
    """Return ``value`` as a YAML single-quoted string (a --set value that stays text)."""
    return "'" + value.replace("'", "''") + "'"


def _true(context, name):
    value = LaunchConfiguration(name).perform(context).strip().lower()
    if value not in ('true', 'false'):
        raise ValueError(f'{name} must be true or false, not {value!r}')
    return value == 'true'


def stack(context):
    """Write OUT/params.yaml as start_buoy.sh does, and return the stack's node actions."""
    namespace = LaunchConfiguration('namespace').perform(context).strip().strip('/')
    home = os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')
    out = os.path.abspath(LaunchConfiguration('out').perform(context) or os.path.join(
        home, PACKAGE, 'buoys', namespace or 'default'))
    params = [os.path.abspath(path) for path in
              LaunchConfiguration('params').perform(context).replace(',', ' ').split()]
    one_process, sim_plant = _true(context, 'one_process'), _true(context, 'sim_plant')
    recorder, mission = _true(context, 'recorder'), _true(context, 'mission')
    mission_file = LaunchConfiguration('mission_file').perform(context)
    if mission_file:
        if not mission:
            raise ValueError('mission_file and mission:=false together')
        mission_file = os.path.abspath(mission_file)
    state_dir, data_dir = os.path.join(out, 'state'), os.path.join(out, 'data')
    for folder in (out, state_dir, data_dir):
        os.makedirs(folder, exist_ok=True)
    # What scripts/lib/stack.sh's stack_prepare adds for start_buoy.sh.
    sets = [f'trajectory_publisher.wait_for_subscribers={1 + int(recorder)}',
            f'recorder.output={os.path.join(out, "bags")}', 'recorder.split=cast',
            f'/**.state_dir={_text(state_dir)}']
    if mission:
        sets += [f'mission.mission_file={_text(mission_file)}',
                 f'mission.data_dir={_text(data_dir)}']
    try:
        prepare(out, None, params, sets)
        if mission_file:
            from tether_mpc.io.missions import load_mission
            from tether_mpc.io.params import collect_parameters
            from tether_mpc.io.params import node_settings
            merged = collect_parameters([os.path.join(out, 'params.yaml')])
            load_mission(mission_file, node_settings(merged, 'mission'))
    except (SettingsError, CastPlanError, ValueError) as error:
        raise RuntimeError(f'buoy.launch.py: {error}') from None
    common = {'package': PACKAGE, 'namespace': '/' + namespace if namespace else '',
              'parameters': [os.path.join(out, 'params.yaml')], 'output': 'both',
              'additional_env': {'TETHER_EXIT_WITH_PARENT': '1'}}
    # In a session of its own (setsid: the terminal's Ctrl-C does not reach it).
    alone = {**common, 'prefix': 'setsid'}

    def winch_exit(name):
        return [LogInfo(msg=f'buoy.launch.py: {name} exited: stopping the rest (motor first)'),
                EmitEvent(event=Shutdown(reason=f'{name} exited'))]

    if one_process:
        first = Node(executable=BUOY, exec_name=BUOY, on_exit=winch_exit(BUOY),
                     arguments=[] if sim_plant else [NO_SIM_PLANT], **common)
        winch = [first]
    else:
        first = Node(executable=STEPPER, exec_name=STEPPER, on_exit=winch_exit(STEPPER),
                     **common)
        winch = [first] + [
            StoppedAfter([first], executable=name, exec_name=name, on_exit=winch_exit(name),
                         **alone)
            for name in NODES if name != STEPPER and (sim_plant or name != 'sim_plant')]
    after_winch = []
    if mission:
        after_winch.append(StoppedAfter([first], executable='mission', exec_name='mission',
                                        **alone))
    actions = []
    if recorder:
        actions.append(StoppedAfter(winch + after_winch, executable='recorder',
                                    exec_name='recorder', **alone))
    actions += [LogInfo(msg=f'buoy.launch.py: run folder {out}; bags in {out}/bags; '
                        f'namespace /{namespace}')]
    return actions + winch + after_winch


def generate_launch_description():
    """Return the launch description: the arguments, then the stack (see the module)."""
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description)
         for name, (default, description) in ARGUMENTS.items()]
        + [OpaqueFunction(function=stack)])
