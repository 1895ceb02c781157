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
What a user of the ``ros2`` command line and of the scripts does to a running stack.

Parameters set as ``ros2 param set`` does (rclpy's AsyncParameterClient), dumps reloaded as
``ros2 param dump`` writes them, the scripts in ``ros2 run`` mode against a stand-in for ros2cli
that behaves as ros2run does, nodes that die mid-cast, and a second stack in one namespace.
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from std_msgs.msg import Float64
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import executable
from tether_mpc.stack import last
from tether_mpc.stack import NODES
from tether_mpc.stack import Probe
from tether_mpc.stack import processes_of
from tether_mpc.stack import ros_env
from tether_mpc.stack import scaled
from tether_mpc.stack import start_cast_script
import yaml

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'


def _wait_for_exit(pids, timeout):
    deadline = time.monotonic() + scaled(timeout)
    while time.monotonic() < deadline and any(_alive(pid) for pid in pids):
        time.sleep(0.1)
    return [pid for pid in pids if _alive(pid)]


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f'/proc/{pid}/stat')
    return not (status.exists() and status.read_text().split(') ')[-1].startswith('Z'))


def test_use_sim_time_is_refused_on_every_node_mid_move_and_the_winch_still_obeys(
        stacks, start_stack, tmp_path, one_process):
    stack, probe = start_stack('/clock_test', one_process=one_process)
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    setpoints = probe.record(Float64, 'depth_setpoint', COMMAND_QOS)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    assert probe.wait_for_subscriber(command)
    assert probe.spin_until(lambda: true_depth, 20.0)
    assert probe.command(command, Float64(data=8.0))['accepted']
    assert probe.spin_until(lambda: last(true_depth, 0.0) > 1.0, 20.0)
    for name in NODES:
        client = probe.parameter_client(name)
        results = probe.result(client.set_parameters([Parameter('use_sim_time', value=True)]))
        assert results is not None, f'{name} did not answer'
        assert not results.results[0].successful, f'{name} took use_sim_time'
        assert 'use_sim_time' in results.results[0].reason
    # Still obeying: a command to 1 m turns the payload round, and it arrives.
    command.publish(Float64(data=1.0))
    assert probe.spin_until(lambda: last(setpoints, 0.0) < 1.05 and
                            abs(last(true_depth) - 1.0) < 0.1, 60.0), last(true_depth)
    assert max(depth for _, depth in true_depth) < 8.0
    # And every node stops on SIGINT.
    assert set(stack.stop().values()) == {0}


def test_use_sim_time_at_start_is_refused_with_a_reason(tmp_path):
    result = subprocess.run(
        [executable('stepper_pfm'), '--ros-args', '-p', 'use_sim_time:=true'],
        env=ros_env(), capture_output=True, text=True, timeout=scaled(60))
    assert result.returncode == 2
    assert 'use_sim_time is not supported' in result.stdout + result.stderr


def _dump(probe, node):
    """Return what ``ros2 param dump`` writes for ``node`` (and the raw values)."""
    from rclpy.parameter import parameter_value_to_python
    client = probe.parameter_client(node)
    names = probe.result(client.list_parameters()).result.names
    values = probe.result(client.get_parameters(names)).values
    parameters = {name: parameter_value_to_python(value) for name, value in zip(names, values)}
    return {f'{probe.node.get_namespace()}/{node}': {'ros__parameters': parameters}}, values


def test_param_dump_reloads_and_doubles_stay_doubles(start_stack, tmp_path):
    stack, probe = start_stack('/dump_test', nodes=('sim_plant', 'dmc_controller'),
                               sets=['/**.max_pulse_rate=1500'])
    dump, values = _dump(probe, 'sim_plant')
    parameters = dump['/dump_test/sim_plant']['ros__parameters']
    assert parameters['displacement_times'] == []
    names = list(parameters)
    assert values[names.index('displacement_times')].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    # `max_pulse_rate: 1500` in the file is the double 1500.0.
    assert values[names.index('max_pulse_rate')].type == ParameterType.PARAMETER_DOUBLE
    # The dump loads back into a fresh node, which then holds the same values.
    dump_file = tmp_path / 'dump.yaml'
    reloaded = {'/reload/sim_plant': {'ros__parameters': parameters}}
    dump_file.write_text(yaml.safe_dump(reloaded))
    log = open(tmp_path / 'reload.log', 'w')
    node = subprocess.Popen([executable('sim_plant'), '--ros-args', '--params-file',
                             str(dump_file), '-r', '__ns:=/reload'],
                            stdout=log, stderr=subprocess.STDOUT, env=ros_env(),
                            start_new_session=True)
    try:
        other = Probe('/reload', name='reload_probe')
        try:
            again, _ = _dump(other, 'sim_plant')
        finally:
            other.close()
        assert node.poll() is None, (tmp_path / 'reload.log').read_text()
        assert again['/reload/sim_plant']['ros__parameters'] == parameters
        # `ros2 param load` of the running node's own dump: every value is taken, through the
        # parameter services (read-only ones and use_sim_time false among them), and describe
        # says read-only for the displacements, which no set may change.
        other = Probe('/reload', name='load_probe')
        try:
            client = other.parameter_client('sim_plant')
            from rclpy.parameter import get_parameter_value
            # As ros2param loads a file: each value's type guessed from its YAML text (a dumped
            # `[]` is an empty bool array).
            loaded = other.result(client.set_parameters([
                Parameter.from_parameter_msg(ParameterMsg(
                    name=name, value=get_parameter_value(yaml.safe_dump(value))))
                for name, value in parameters.items()]))
            assert [r.successful for r in loaded.results] == [True] * len(parameters), \
                [r.reason for r in loaded.results if not r.successful]
            described = other.result(client.describe_parameters(
                ['displacement_times', 'use_sim_time', 'fluid_density'])).descriptors
            assert [d.read_only for d in described] == [True, True, False]
            refused = other.result(client.set_parameters(
                [Parameter('displacement_times', value=[1.0])])).results[0]
            assert not refused.successful and 'read-only' in refused.reason
        finally:
            other.close()
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=scaled(10))
        log.close()
    # `ros2 param set .../dmc_controller error_weight 2` sends an integer: taken as 2.0.
    client = probe.parameter_client('dmc_controller')
    result = probe.result(client.set_parameters([Parameter('error_weight', value=2)]))
    assert result.results[0].successful, result.results[0].reason
    value = probe.result(client.get_parameters(['error_weight'])).values[0]
    assert value.type == ParameterType.PARAMETER_DOUBLE and value.double_value == 2.0
    described = probe.result(client.describe_parameters(['error_weight'])).descriptors[0]
    assert described.type == ParameterType.PARAMETER_DOUBLE


def test_node_executables_answer_help_and_refuse_stray_arguments():
    shown = subprocess.run([executable('stepper_pfm'), '--help'], capture_output=True,
                           text=True, timeout=scaled(60), env=ros_env())
    assert shown.returncode == 0
    assert 'usage: ros2 run tether_mpc stepper_pfm' in shown.stdout
    assert re.search(r'^  max_pulse_rate \(default 1500\.0\): .*\[Hz\]', shown.stdout, re.M)
    stray = subprocess.run([executable('dmc_controller'), 'oops'], capture_output=True,
                           text=True, timeout=scaled(60), env=ros_env())
    assert stray.returncode == 2 and 'unknown argument(s) oops' in stray.stderr
    # The one-process buoy runs the stack's nodes, and answers the same way.
    from tether_mpc.nodes.buoy import BUOY_NODES
    assert sorted(cls.NAME for cls in BUOY_NODES) == sorted(NODES)
    shown = subprocess.run([executable('buoy'), '--help'], capture_output=True, text=True,
                           timeout=scaled(60), env=ros_env())
    assert shown.returncode == 0 and 'usage: ros2 run tether_mpc buoy' in shown.stdout
    stray = subprocess.run([executable('buoy'), 'oops'], capture_output=True, text=True,
                           timeout=scaled(60), env=ros_env())
    assert stray.returncode == 2 and 'unknown argument(s) oops' in stray.stderr


def test_a_settings_node_takes_a_context_namespace_and_overrides_as_rclpy_nodes_do():
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter as RclpyParameter
    from tether_mpc.core.settings import DepthEnvelope
    from tether_mpc.nodes.dmc_controller import DmcControllerNode
    from tether_mpc.nodes.settings_node import StartupError
    context = Context()
    rclpy.init(context=context)
    try:
        node = DmcControllerNode(context=context, namespace='/in_process',
                                 parameter_overrides=[RclpyParameter('max_depth', value=8)])
        try:
            # An integer for a double setting is the double, as in a parameter file.
            assert node.settings[DepthEnvelope].max_depth == 8.0
            assert node.get_parameter('max_depth').type_ == RclpyParameter.Type.DOUBLE
            assert node.get_namespace() == '/in_process'
            with pytest.raises(StartupError, match='already running'):
                DmcControllerNode(context=context, namespace='/in_process')
        finally:
            node.destroy_node()
        with pytest.raises(StartupError, match=r'unknown parameter\(s\) bogus'):
            DmcControllerNode(context=context, namespace='/in_process_2',
                              parameter_overrides=[RclpyParameter('bogus', value=1)])
        with pytest.raises(StartupError, match='control_horizon: 500 moves is above'):
            DmcControllerNode(context=context, namespace='/in_process_3',
                              cli_args=['--ros-args', '-p', 'control_horizon:=500'])
    finally:
        rclpy.try_shutdown(context=context)


def _another_value(node, name, value):
    """Return a value of ``value``'s type other than it, within the setting's range if any."""
    owner = node._owner.get(name)
    spec = owner.specs()[name][1] if owner else None
    bounded = spec is not None and spec.low is not None and spec.high is not None
    if isinstance(value, bool):
        return not value
    if isinstance(value, (int, float)):
        kind = type(value)
        if bounded:
            return kind(spec.high) if value != kind(spec.high) else kind(spec.low)
        return value + kind(1)
    if isinstance(value, str):
        if spec is not None and spec.choices:
            return next(choice for choice in spec.choices if choice != value)
        return value + 'x'
    return [1.0]


def test_describe_says_read_only_exactly_for_what_is_refused_and_own_values_are_taken():
    """
    On every node of the stack: ``ros2 param load`` of its own values succeeds; read-only.

    Every parameter set to the value it has is taken (``use_sim_time`` false, read-only
    settings, rclpy's own read-only ones). Every parameter set to another value (of its type,
    in its range) is refused if and only if ``describe`` says ``read_only``.
    """
    import rclpy
    from rclpy.context import Context
    from tether_mpc.nodes.buoy import BUOY_NODES
    context = Context()
    rclpy.init(context=context)
    try:
        for cls in BUOY_NODES:
            node = cls(context=context, namespace='/describe_test')
            try:
                names = sorted(node._parameters)
                own = [node.get_parameter(name) for name in names]
                assert all(r.successful for r in node.set_parameters(own)), cls.NAME
                assert node.set_parameters_atomically(own).successful, cls.NAME
                read_only = {name for name in names if node.describe_parameter(name).read_only}
                assert {'use_sim_time', 'start_type_description_service'} <= read_only
                for name, parameter in zip(names, own):
                    other = Parameter(name, value=_another_value(node, name, parameter.value))
                    result = node.set_parameters_atomically([other])
                    assert result.successful == (name not in read_only), \
                        f'{cls.NAME}.{name}: {result.reason}'
                    if name in read_only:
                        assert name in result.reason and 'read-only' in result.reason or (
                            name == 'use_sim_time' and 'system clock' in result.reason)
                        assert node.get_parameter(name).value == parameter.value
                    else:
                        assert node.set_parameters_atomically([parameter]).successful
                # The settings' own: read-only exactly when not safe to change while running.
                for owner in cls.SETTINGS:
                    for name, (_, spec) in owner.specs().items():
                        assert (name in read_only) == (not spec.runtime), f'{cls.NAME}.{name}'
                if cls.NAME == 'sim_plant':
                    assert {'displacement_times', 'displacement_offsets',
                            'displacement_durations'} <= read_only
            finally:
                node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


# A stand-in for ros2cli, as the real one behaves: `ros2 pkg prefix` names the install and
# `ros2 run` starts the executable as its child, keeps SIGINT from it and, killed with SIGTERM,
# leaves it running. The "installed" executables are such launchers too, so a script that
# signals only the process it started leaves the node behind.
ROS2RUN = """\
import signal, subprocess, sys
signal.signal(signal.SIGINT, lambda *_: None)            # ros2run swallows Ctrl-C
signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # and orphans its child
child = subprocess.Popen(sys.argv[1:])
while True:
    try:
        sys.exit(child.wait())
    except KeyboardInterrupt:
        pass
"""
ROS2 = """\
#!/usr/bin/env bash
case "$1 $2" in
    "pkg prefix") [ "$3" = tether_mpc ] && echo "$FAKE_PREFIX" && exit 0; exit 1 ;;
    "run tether_mpc") exec "$FAKE_PREFIX/lib/tether_mpc/$3" "${@:4}" ;;
    *) echo "stand-in ros2: $*: not supported" >&2; exit 1 ;;
esac
"""


def _ros2_install(tmp_path):
    """Make a fake sourced install whose executables behave as ros2run does; return its env."""
    bin_dir, prefix = tmp_path / 'bin', tmp_path / 'install'
    lib = prefix / 'lib' / 'tether_mpc'
    for folder in (bin_dir, lib):
        folder.mkdir(parents=True)
    (tmp_path / 'ros2run.py').write_text(ROS2RUN)
    (bin_dir / 'ros2').write_text(ROS2)
    (bin_dir / 'python3').symlink_to(sys.executable)
    for name in NODES + ('buoy', 'recorder', 'cast_monitor', 'winch_command'):
        launcher = lib / name
        launcher.write_text(f'#!/bin/sh\nexec {sys.executable} {tmp_path / "ros2run.py"} '
                            f'{executable(name)} "$@"\n')
    for path in [bin_dir / 'ros2', *lib.iterdir()]:
        path.chmod(0o755)
    env = ros_env()
    env.update(PATH=f'{bin_dir}:{env["PATH"]}', FAKE_PREFIX=str(prefix))
    return env


def test_start_buoy_in_ros2_run_mode_stops_every_node_it_started(tmp_path):
    env = _ros2_install(tmp_path)
    out = tmp_path / 'buoy'
    script = subprocess.Popen(['bash', str(ROOT / 'scripts' / 'start_buoy.sh'), '--out',
                               str(out), '--namespace', 'ros2mode'], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        for line in script.stdout:
            lines.append(line)
            if line.startswith('start_buoy: running'):
                break
        assert any(f'{tmp_path}/install/lib/tether_mpc/stepper_pfm' in line
                   for line in lines), ''.join(lines)
        # Each node (and the recorder) under a launcher of its own, as ros2run starts them.
        deadline = time.monotonic() + scaled(30.0)
        while len(processes_of(out)) < 2 * (len(NODES) + 1) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(processes_of(out)) >= 2 * (len(NODES) + 1)
        script.send_signal(signal.SIGINT)
        rest, _ = script.communicate(timeout=scaled(60))
        assert 'all nodes stopped' in rest, rest
        assert script.returncode == 130
        assert _wait_for_exit(processes_of(out), 5.0) == [], 'nodes outlived their script'
    finally:
        # Whatever failed above, nothing of this test runs on into the next one.
        script.kill()
        subprocess.run(['pkill', '-KILL', '-f', str(out / 'params.yaml')])


def test_a_node_killed_mid_cast_fails_the_run_naming_it(stacks, tmp_path):
    out = tmp_path / 'run'
    script = start_cast_script(out, '--cast', str(CONFIG / 'casts' / 'shallow.yaml'),
                               '--params', str(CONFIG / 'bench.yaml'), '--start-delay', '1.0')
    stacks.append(script)  # killed if the test fails: its nodes go with it
    assert script.poll() is None
    pid = int(re.search(r'started stepper_pfm \(pid (\d+)\)',
                        _read_until(script, 'started cast_monitor')).group(1))
    os.kill(pid, signal.SIGKILL)
    rest, _ = script.communicate(timeout=scaled(60))
    assert script.returncode == 1, rest
    assert 'stepper_pfm was killed by signal 9 (KILL)' in rest
    assert 'run_cast: FAILED: stepper_pfm was killed by signal 9' in rest
    assert 'summary in' not in rest
    assert _wait_for_exit(processes_of(out), 5.0) == []


def _read_until(script, marker):
    text = ''
    for line in script.stdout:
        text += line
        if marker in line:
            return text
    return text


def test_nodes_do_not_outlive_a_killed_script(stacks, tmp_path, one_process):
    out = tmp_path / 'run'
    script = start_cast_script(out, '--cast', str(CONFIG / 'casts' / 'shallow.yaml'),
                               '--params', str(CONFIG / 'bench.yaml'), '--start-delay', '1.0',
                               *(['--one-process'] if one_process else []))
    stacks.append(script)
    assert script.poll() is None and processes_of(out)
    script.kill()
    script.wait(timeout=scaled(10))
    assert _wait_for_exit(processes_of(out), 10.0) == [], 'nodes ran on with nobody watching'
    log = (out / 'logs' / ('buoy.log' if one_process else 'stepper_pfm.log')).read_text()
    assert 'motor stopped' in log
    assert 'is gone: stopping' in log


def test_a_second_node_of_the_same_name_refuses_to_start(start_stack, tmp_path):
    stack, probe = start_stack('/twice', nodes=('stepper_pfm',))
    assert probe.spin_until(lambda: ('stepper_pfm', '/twice') in
                            probe.node.get_node_names_and_namespaces(), 20.0)
    second = subprocess.run(
        [executable('stepper_pfm'), '--ros-args', '--params-file',
         str(tmp_path / 'twice' / 'params.yaml'), '-r', '__ns:=/twice'],
        env=ros_env(), capture_output=True, text=True, timeout=scaled(60))
    assert second.returncode == 2
    assert '/twice/stepper_pfm is already running' in second.stdout + second.stderr
    assert stack.processes['stepper_pfm'].poll() is None  # the first one goes on


def test_the_bag_has_every_topic_of_the_node_graph(start_stack, tmp_path, one_process):
    stack, probe = start_stack('/graph', nodes=NODES + ('recorder',),
                               sets=[f'recorder.output={tmp_path / "bag"}'],
                               one_process=one_process)
    infrastructure = {'/rosout', '/parameter_events'}

    def endpoints(name, kind):
        query = (probe.node.get_publisher_names_and_types_by_node if kind == 'pub' else
                 probe.node.get_subscriber_names_and_types_by_node)
        try:
            return {topic for topic, _ in query(name, '/graph')} - infrastructure
        except Exception:  # not discovered yet
            return set()

    def graph_topics():
        return set().union(*(endpoints(name, kind) for name in NODES for kind in ('pub', 'sub')))

    # Every node's endpoints discovered, and the recorder subscribed to all of them (it joins
    # the command and preview topics once it has heard the sensors).
    assert probe.spin_until(lambda: all(endpoints(name, 'sub') for name in NODES) and
                            graph_topics() <= endpoints('recorder', 'sub'), 40.0), \
        sorted(graph_topics() - endpoints('recorder', 'sub'))
    wanted = graph_topics()
    assert {'/graph/winch/safety', '/graph/winch/stop', '/graph/winch/cmd_vel'} <= wanted
    stack.stop()
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / 'bag') as reader:
        recorded = {connection.topic for connection in reader.connections}
    assert wanted <= recorded, f'not recorded: {sorted(wanted - recorded)}'
