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
The running stack: the package's node processes over real DDS, watched by a probe node.

These take real time (a few seconds to half a minute each); they are marked ``ros``.
"""

import json
import math
from pathlib import Path
import signal
import subprocess
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMessage
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.msg import ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64
from std_msgs.msg import String
from tether_mpc.core.trajectory import DONE
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import load_cast
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import executable
from tether_mpc.stack import last
from tether_mpc.stack import node_log
from tether_mpc.stack import Probe
from tether_mpc.stack import processes_of
from tether_mpc.stack import ros_env
from tether_mpc.stack import run_cast_script
from tether_mpc.stack import scaled
from tether_mpc.stack import start_cast_script
from tether_mpc.tools.sim import simulate

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'


# As five processes only (33 s a run): in one process the emulated-boards cast compares with
# offline the same way (see the one_process fixture).
def test_tank_cast_on_the_running_stack_is_tracked_and_agrees_with_offline(tmp_path):
    out = tmp_path / 'run'
    result = run_cast_script('--cast', str(CONFIG / 'casts' / 'tank.yaml'), '--params',
                             str(CONFIG / 'tank.yaml'), '--out', str(out),
                             '--start-delay', '1.5')
    assert result.returncode == 0, result.stdout + result.stderr
    online = json.loads((out / 'summary.json').read_text())
    offline = simulate(load_cast(CONFIG / 'casts' / 'tank.yaml'),
                       collect_parameters([CONFIG / 'tank.yaml'])).summary
    # The paper's Table 2 reports 9.3e-4 m^2 for this run; offline dmc gives 2.5e-5.
    assert online['mse_m2'] < 5e-5
    assert online['mse_m2'] == pytest.approx(offline['mse_m2'], rel=0.25)
    assert online['rmse_m'] < offline['rmse_m'] + 0.002
    assert online['samples'] == pytest.approx(offline['samples'], abs=2)
    assert online['pulses'] == pytest.approx(offline['pulses'], rel=0.05)
    # The motor worked as hard: a feed-forward that took late readings for a period's worth
    # of setpoint doubled the pulse-rate variation online (14707 Hz against 7837 offline).
    assert online['pulse_rate_tv_hz'] == pytest.approx(offline['pulse_rate_tv_hz'], rel=0.3)
    assert online['controller'] == 'dmc' and online['qp_fallbacks'] == 0
    # The run was recorded; the report rebuilt from the bag scores it the same.
    from tether_mpc.tools.report import main as report
    assert report([str(out), '--json']) == 0
    assert (out / 'report.png').stat().st_size > 10000
    from tether_mpc.tools.report import load_run
    _, replayed = load_run(out)
    # Both heard the same best-effort stream; on a loaded machine one may miss a few.
    assert replayed['samples'] == pytest.approx(online['samples'], rel=0.03)
    assert replayed['mse_m2'] == pytest.approx(online['mse_m2'], rel=0.1)
    # Every node stopped, the motor first.
    assert 'all nodes stopped' in result.stdout
    assert 'motor stopped' in node_log(out / 'logs', 'stepper_pfm')
    assert processes_of(out) == []
    # The monitor's summary reached the script's output (its log existed before the follower).
    assert '"mse_m2"' in result.stdout


def test_a_depth_command_mid_move_turns_smoothly_and_refused_commands_change_nothing(
        stacks, start_stack, tmp_path, one_process):
    stack, probe = start_stack('/cmd_test', sets=['sim_plant.noise_std=0.002'],
                               one_process=one_process)
    setpoints = probe.record(Float64, 'depth_setpoint', COMMAND_QOS)
    true_depth = probe.record(Float64, 'sim/true_depth', SENSOR_QOS)
    states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    cast = probe.publisher(String, 'cast_plan', COMMAND_QOS)
    assert probe.wait_for_subscriber(command)
    assert probe.spin_until(lambda: true_depth, 10.0)
    assert probe.command(command, Float64(data=3.0))['accepted']
    assert probe.spin_until(lambda: last(setpoints, 0.0) > 1.0, 10.0)
    command.publish(Float64(data=0.5))  # while moving down fast
    # A depth command's move ends 'done': arrived, and the setpoint stays there.
    assert probe.spin_until(lambda: last(states, {}).get('state') == DONE
                            and last(states)['target_depth'] == 0.5, 20.0)
    probe.spin_for(2.0)
    values = np.array([v for _, v in setpoints])
    # The planner's ticks between two setpoints: a late tick on a loaded machine skips a period
    # (rclpy does not run missed ones), and its setpoint is then two periods on.
    ticks = np.maximum(np.round(np.diff([t for t, _ in setpoints]) / 0.05), 1.0)
    speed = np.diff(values) / (0.05 * ticks)
    # Continuous in depth and in speed: no step beyond what the planning limits allow.
    max_speed = 0.8 * 1500 * 0.5e-3
    max_accel = 0.8 * 6000 * 0.5e-3
    assert np.max(np.abs(speed)) < max_speed * 1.05
    assert np.max(np.abs(np.diff(speed))) < max_accel * 0.05 * 1.5
    assert values.max() > 1.0 and values[-1] == 0.5
    assert abs(last(true_depth) - 0.5) < 0.02

    held = len(setpoints)
    for bad in (-1.0, 11.0, math.nan):
        command.publish(Float64(data=bad))
    cast.publish(String(data='segments: [{depth: 1.0, hold_time: -3}]'))
    cast.publish(String(data='{not yaml'))
    probe.spin_for(1.5)
    assert {v for _, v in setpoints[held:]} == {0.5}
    assert last(states)['plan'] == 2
    log = stack.log('trajectory_publisher')
    # Throttled per kind of fault: -1 and 11 m share one warning (each is answered on
    # command_result, see test_ros_commands.py).
    assert log.count('refused') >= 4
    assert 'outside 0 .. 10 m' in log and 'segment 1: hold_time must not be negative' in log


def test_two_buoys_in_two_namespaces_run_casts_at_once_without_cross_talk(tmp_path):
    casts = {'buoy_a': {'depth': 0.3}, 'buoy_b': {'depth': 0.8}}
    runs = {}
    for name, segment in casts.items():
        plan = tmp_path / f'{name}.yaml'
        plan.write_text(json.dumps({'start_depth': 0.0, 'segments': [
            {'depth': segment['depth'], 'move_time': 3.0, 'hold_time': 2.0},
            {'depth': 0.0, 'move_time': 3.0}]}))
        runs[name] = subprocess.Popen(
            ['bash', str(ROOT / 'scripts' / 'run_cast.sh'), '--quiet', '--cast', str(plan),
             '--namespace', name, '--out', str(tmp_path / name), '--start-delay', '1.5'],
            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        outputs = {name: process.communicate(timeout=scaled(90))[0]
                   for name, process in runs.items()}
    finally:  # a buoy left running would hold its node names for the next test
        for process in runs.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                process.wait(timeout=scaled(30))
    for name, process in runs.items():
        assert process.returncode == 0, outputs[name]
        summary = json.loads((tmp_path / name / 'summary.json').read_text())
        assert summary['namespace'] == f'/{name}'
        # Online agrees with offline within what the sensor noise alone spreads offline runs by,
        # where the machine gave both stacks their control periods (14 processes on 2 cores:
        # held with a CPU burner on one core, scripts/test.sh --under-load; once, with the
        # burner and two other test suites beside it, 16x offline in the moves). A stack that
        # missed periods is still held to its own depth below.
        offline = [simulate(load_cast(tmp_path / f'{name}.yaml'), seed=seed).summary['mse_m2']
                   for seed in range(1, 7)]
        periods = summary['duration_s'] / summary['control_period_s']
        if summary['samples'] >= 0.95 * periods:
            assert 0.7 * min(offline) <= summary['mse_m2'] <= 1.3 * max(offline), (
                summary, offline, (tmp_path / name / 'logs' / 'stepper_pfm.log').read_text())
        samples = np.genfromtxt(tmp_path / name / 'samples.csv', delimiter=',', names=True)
        # Each buoy went to its own depth, and only there.
        assert samples['true_depth_m'].max() == pytest.approx(casts[name]['depth'], abs=0.05)


def test_killing_the_controller_stops_the_stepper_within_the_watchdog_time(start_stack, tmp_path):
    stack, probe = start_stack('/watchdog_test')
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    assert probe.wait_for_subscriber(command)
    assert probe.spin_until(lambda: rates, 10.0)
    probe.spin_for(0.5)
    command.publish(Float64(data=5.0))
    assert probe.spin_until(lambda: last(rates, 0.0) > 1000.0, 10.0)
    killed = time.monotonic()
    stack.kill('dmc_controller')
    assert probe.spin_until(lambda: last(rates) == 0.0, 5.0)
    stopped = next(t for t, v in rates if t > killed and v == 0.0)
    # The watchdog's time: command_timeout (0.25 s), then the ramp at max_pulse_accel
    # (at most 1500 / 6000 = 0.25 s), plus the watchdog's own 20 ms tick. A safety figure,
    # not stretched: it holds with a CPU burner on one of two cores (test.sh --under-load).
    assert stopped - killed < 0.25 + 0.25 + 0.1
    assert 'no winch/cmd_vel for' in stack.log('stepper_pfm')
    probe.spin_for(0.5)
    assert {v for t, v in rates if t > stopped} == {0.0}


def _set_parameter(probe, node, name, value, kind):
    client = probe.node.create_client(SetParameters, f'{node}/set_parameters')
    assert client.wait_for_service(timeout_sec=10.0)
    field = {ParameterType.PARAMETER_DOUBLE: 'double_value',
             ParameterType.PARAMETER_INTEGER: 'integer_value'}[kind]
    request = SetParameters.Request(parameters=[ParameterMessage(
        name=name, value=ParameterValue(type=kind, **{field: value}))])
    future = client.call_async(request)
    assert probe.spin_until(future.done, 10.0)
    return future.result().results[0]


def test_bad_parameter_values_are_refused_with_a_clear_message(start_stack, tmp_path):
    result = subprocess.run(
        [executable('dmc_controller'), '--ros-args', '-p', 'control_horizon:=500'],
        env=ros_env(), capture_output=True, text=True, timeout=scaled(30))
    assert result.returncode == 2
    assert 'control_horizon: 500 moves is above the maximum 50' in result.stderr
    assert '(range 1 .. 50)' in result.stderr

    result = subprocess.run(
        [executable('dmc_controller'), '--ros-args', '-p', 'prediction_horizon:=10'],
        env=ros_env(), capture_output=True, text=True, timeout=scaled(30))
    assert result.returncode == 2  # within its range, but longer than the horizon
    assert 'must not exceed prediction_horizon' in result.stderr

    result = subprocess.run(
        [executable('trajectory_publisher'), '--ros-args', '-p', 'cast_file:=/no/such.yaml'],
        env=ros_env(), capture_output=True, text=True, timeout=scaled(30))
    assert result.returncode == 2 and 'cannot read cast plan /no/such.yaml' in result.stderr

    stack, probe = start_stack('/param_test', nodes=('dmc_controller',))
    node = 'dmc_controller'
    refused = _set_parameter(probe, node, 'move_weight', -1.0, ParameterType.PARAMETER_DOUBLE)
    assert not refused.successful and 'move_weight' in refused.reason
    read_only = _set_parameter(probe, node, 'prediction_horizon', 100,
                               ParameterType.PARAMETER_INTEGER)
    assert not read_only.successful and 'read-only' in read_only.reason
    taken = _set_parameter(probe, node, 'move_weight', 0.01, ParameterType.PARAMETER_DOUBLE)
    assert taken.successful
    probe.spin_for(0.3)
    assert 'move_weight set to 0.01' in stack.log(node)
    assert stack.stop() == {node: 0}


def test_stale_depth_commands_zero_and_the_controller_resumes_without_a_jump(start_stack,
                                                                             tmp_path):
    """The probe is the plant: it publishes depth, then goes silent, then comes back."""
    from geometry_msgs.msg import Twist
    stack, probe = start_stack('/stale_test',
                               nodes=('dmc_controller', 'trajectory_publisher'))
    speeds = probe.record(Twist, 'winch/cmd_vel', COMMAND_QOS, lambda m: m.linear.z)
    status = probe.record(String, 'controller_status', LATCHED_QOS,
                          lambda m: json.loads(m.data)['state'])
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    assert probe.wait_for_subscriber(command)
    # Both nodes hear the depth (the planner while idle), and the controller's latched status
    # has reached the probe: discovery done both ways before the test's clock starts.
    assert probe.wait_for_subscriber(depth, count=2)
    assert probe.spin_until(lambda: status, 10.0)

    def feed(seconds, value):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            depth.publish(Float64(data=value))
            probe.spin_for(0.05)

    feed(1.0, 1.0)
    command.publish(Float64(data=1.2))  # a small move: the controller asks to go down
    feed(0.5, 1.0)
    assert last(status) == 'running' and last(speeds) < 0.0
    probe.spin_for(0.6)  # silence
    assert last(status) == 'depth stale' and last(speeds) == 0.0
    assert 'no depth for 0.25 s: commanding zero speed' in stack.log('dmc_controller')
    resumed = len(speeds)
    feed(0.3, 1.0)
    first = speeds[resumed][1]
    assert last(status) == 'running'
    # From a stop, one control period at max_pulse_accel: 6000 Hz/s * 0.05 s * 0.5 mm.
    assert abs(first) <= 6000 * 0.05 * 0.5e-3 + 1e-9


def test_depth_sensor_publishes_only_plausible_readings_and_tares_on_request(start_stack,
                                                                             tmp_path):
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import Empty
    stack, probe = start_stack('/sensor_test', nodes=('depth_sensor',))
    depths = probe.record(Float64, 'depth', SENSOR_QOS)
    pressure = probe.publisher(FluidPressure, 'pressure', SENSOR_QOS)
    tare = probe.publisher(Empty, 'tare', COMMAND_QOS)
    assert probe.wait_for_subscriber(pressure) and probe.wait_for_subscriber(tare)
    rho_g = 1029.0 * 9.80665

    def send(*values):
        for value in values:
            pressure.publish(FluidPressure(fluid_pressure=value))
            probe.spin_for(0.05)

    # Best effort: readings before both ends have matched may be lost, so warm up first.
    assert probe.spin_until(lambda: send(101325.0 + 2.0 * rho_g) or depths, 10.0)
    probe.spin_for(0.2)
    seen = len(depths)
    send(math.nan, 101325.0 + 2.01 * rho_g, 1.0e7, 101325.0 + 9.0 * rho_g,
         101325.0 + 2.02 * rho_g)
    probe.spin_for(0.3)
    assert [round(v, 3) for _, v in depths[seen:]] == [2.01, 2.02]
    log = stack.log('depth_sensor')
    assert 'not a finite number' in log and 'outside the sensor range' in log
    assert 'depth jumped' in log

    tare.publish(Empty())
    probe.spin_for(0.3)
    send(*[100000.0] * 25)  # the payload lifted out: this pressure is now the surface
    probe.spin_for(0.3)
    assert abs(last(depths)) < 1e-6
    assert 'tared: surface pressure 100000.0 Pa' in stack.log('depth_sensor')


def test_ctrl_c_during_a_cast_stops_the_motor_first_and_leaves_no_process(
        stacks, tmp_path, one_process):
    out = tmp_path / 'run'
    script = start_cast_script(out, '--cast', str(CONFIG / 'casts' / 'deep.yaml'),
                               '--start-delay', '0.5', *(['--one-process'] if one_process else []))
    stacks.append(script)  # killed if the test fails: its nodes go with it
    time.sleep(1.0)  # mid-descent
    script.send_signal(signal.SIGINT)
    output, _ = script.communicate(timeout=scaled(30))
    assert script.returncode == 130, output
    assert output.index('stopping the motor first') < output.index('all nodes stopped')
    assert 'motor stopped' in node_log(out / 'logs', 'stepper_pfm')
    assert processes_of(out) == []


def test_an_open_loop_run_identifies_the_simulated_winch(tmp_path):
    out = tmp_path / 'open_loop'
    result = subprocess.run(
        ['bash', str(ROOT / 'scripts' / 'open_loop.sh'), '--params', str(CONFIG / 'tank.yaml'),
         '--set', 'sim_plant.lag=0.3', '--profile', '800:2 0:1 -800:2 0:1 1200:1 0:1',
         '--out', str(out)], env=ros_env(), capture_output=True, text=True, timeout=scaled(120))
    assert result.returncode == 0, result.stdout + result.stderr
    identified = (out / 'identified.yaml').read_text()
    values = dict(line.split(':') for line in identified.splitlines()
                  if line.startswith('    '))
    assert float(values['    model_gain']) == pytest.approx(1.0e-4, rel=0.03)
    assert float(values['    model_lag']) == pytest.approx(0.3, abs=0.06)
    assert float(values['    noise_std']) == pytest.approx(0.005, rel=0.3)


def test_a_cast_through_the_emulated_boards_tracks_as_with_sim_plant(tmp_path, one_process):
    """stepper_pfm and depth_sensor on their serial path (raw D1/D2 + PROM), boards emulated."""
    out = tmp_path / 'run'
    # The tank profile, shortened to 12 s: down, a hold, back up.
    plan = tmp_path / 'cast.yaml'
    plan.write_text('{start_depth: 0.0, segments: [{depth: 0.5, move_time: 6.0, hold_time: 2.0}, '
                    '{depth: 0.0, move_time: 4.0}]}')
    result = run_cast_script('--emulate', '--cast', str(plan),
                             '--params', str(CONFIG / 'tank.yaml'), '--set',
                             'depth_sensor.sensor_output=raw', '--out', str(out),
                             '--start-delay', '1.0', *(['--one-process'] if one_process else []))
    assert result.returncode == 0, result.stdout + result.stderr
    online = json.loads((out / 'summary.json').read_text())
    offline = simulate(load_cast(plan), collect_parameters([CONFIG / 'tank.yaml'])).summary
    assert online['mse_m2'] == pytest.approx(offline['mse_m2'], rel=0.25)
    assert online['samples'] == pytest.approx(offline['samples'], abs=3)
    # One process logs every node's lines, each under its node's name, into buoy.log.
    logs = {name: (out / 'logs' / f'{"buoy" if one_process else name}.log').read_text()
            for name in ('stepper_pfm', 'depth_sensor')}
    assert 'stepper board connected' in logs['stepper_pfm']
    assert 'sensor board connected' in logs['depth_sensor'] and '(raw readings)' in \
        logs['depth_sensor']
    assert not [line for line in logs['depth_sensor'].splitlines()
                if 'WARN' in line and '[depth_sensor]' in line]


def test_the_operator_stop_overrides_the_controller_until_released(
        start_stack, tmp_path, one_process):
    from std_msgs.msg import Bool
    stack, probe = start_stack('/stop_test', one_process=one_process)
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, lambda m: json.loads(m.data))
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    stop = probe.publisher(Bool, 'winch/stop', COMMAND_QOS)
    assert probe.wait_for_subscriber(command) and probe.wait_for_subscriber(stop)
    assert probe.spin_until(lambda: rates, 10.0)
    probe.spin_for(0.5)
    command.publish(Float64(data=5.0))
    assert probe.spin_until(lambda: last(rates, 0.0) > 500.0, 10.0)
    stopped_at = time.monotonic()
    stop.publish(Bool(data=True))
    assert probe.spin_until(lambda: last(rates) == 0.0, 1.0)
    assert time.monotonic() - stopped_at < 0.2  # at once, no ramp
    probe.spin_for(1.0)  # the controller keeps asking; nothing moves
    assert {v for t, v in rates if t > stopped_at + 0.2} == {0.0}
    assert last(safety)['state'] == 'operator stop' and last(safety)['latched']
    stop.publish(Bool(data=False))
    assert probe.spin_until(lambda: last(rates, 0.0) > 100.0, 5.0)
    assert probe.spin_until(lambda: last(safety)['state'] == 'ok'
                            and not last(safety)['latched'], 2.0)
    assert 'operator stop: motor stopped' in stack.log('stepper_pfm')


def test_a_board_unplugged_mid_cast_and_a_payload_held_fast_are_caught(stacks, tmp_path):
    """Through the emulated boards: the port goes and returns; then the payload sticks."""
    out = tmp_path / 'run'
    plan = tmp_path / 'cast.yaml'
    plan.write_text('{start_depth: 0.0, segments: [{depth: 5.0, move_time: 12.0, '
                    'hold_time: 4.0}]}')
    script = start_cast_script(out, '--emulate', '--cast', str(plan), '--params',
                               str(CONFIG / 'bench.yaml'), '--start-delay', '0.5')
    stacks.append(script)
    emulator = subprocess.run(['pgrep', '-f', f'tether_mpc.tools.emulator.*{out}'],
                              capture_output=True, text=True).stdout.split()
    assert len(emulator) == 1
    time.sleep(2.0)
    subprocess.run(['kill', '-USR1', emulator[0]], check=True)  # unplug for 1.5 s
    time.sleep(3.5)
    subprocess.run(['kill', '-USR2', emulator[0]], check=True)  # the payload sticks
    stepper_log = out / 'logs' / 'stepper_pfm.log'
    deadline = time.monotonic() + scaled(30.0)
    while time.monotonic() < deadline and 'stall or slack (latched' not in stepper_log.read_text():
        time.sleep(0.1)
    # Latched: the motor is held and the cast waits, paused, for the operator.
    probe = Probe('/', name='stall_probe')
    try:
        rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
        states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
        assert probe.spin_until(lambda: last(states, {}).get('state') == 'paused', 10.0)
        assert probe.spin_until(lambda: len(rates) > 20, 10.0)
        assert {rate for _, rate in rates} == {0.0}
    finally:
        probe.close()
    assert script.poll() is None  # still waiting: the monitor's timeout stops while paused
    subprocess.run(['kill', '-USR2', emulator[0]], check=True)  # the payload is freed
    release = subprocess.run([executable('winch_command'), '--release'], env=ros_env(),
                             capture_output=True, text=True, timeout=scaled(60))
    assert release.returncode == 0, release.stdout + release.stderr
    output, _ = script.communicate(timeout=scaled(90))
    assert script.returncode == 0, output  # the rest of the cast ran from where it stopped
    stepper = stepper_log.read_text()
    assert 'stepper board:' in stepper and ('lost' in stepper or 'cannot open' in stepper)
    assert stepper.count('stepper board connected') >= 2  # and stopped on reconnecting
    assert 'safety: motor held: stall or slack (latched' in stepper
    assert 'released: stall or slack' in stepper
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['plan_source'].endswith(' (resumed)')
    samples = np.genfromtxt(out / 'samples.csv', delimiter=',', names=True)
    assert abs(samples['depth_m'][-1] - 5.0) < 0.05
