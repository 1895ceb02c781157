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

"""A recorder whose disk fills, one bag per cast, and the boards' path, on the running stack."""

import json
import re
import shutil
import subprocess
import time

from geometry_msgs.msg import Twist
import pytest
from std_msgs.msg import Float64
from std_msgs.msg import String
from test_bags import make_mcap_reader
from test_bags import small_disk  # noqa: F401 (a fixture)
from tether_mpc.core.disk import day_folder
from tether_mpc.core.ms5837 import crc4
from tether_mpc.core.ms5837 import DepthConverter
from tether_mpc.core.settings import WinchLimits
from tether_mpc.io.bag import read_bag
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.nodes.recorder import RECORDING_FAILED
from tether_mpc.stack import last
from tether_mpc.stack import Probe
from tether_mpc.stack import Stack
from tether_mpc.tools.emulator import COEFFICIENTS
from tether_mpc.tools.emulator import PROM
from tether_mpc.tools.emulator import raw_for
from tether_mpc.tools.emulator import SensorBoard
from tether_mpc.tools.emulator import StepperBoard
import yaml

pytestmark = pytest.mark.ros


def _flushed(bag, topic):
    """Return how many messages of ``topic`` the bag's last flush holds."""
    try:
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    except FileNotFoundError:
        return 0
    return sum(t['message_count'] for t in info['topics_with_message_count']
               if t['topic_metadata']['name'] == topic)


@pytest.mark.parametrize('on_failure', ['continue', 'stop'])
def test_a_recorder_whose_disk_fills_says_why_exits_3_and_the_winch_does_as_configured(
        small_disk, stacks, tmp_path, on_failure):  # noqa: F811 (the fixture)
    make_mcap_reader()  # a second reader checks the bag: skipped first without it
    bag = small_disk / 'bag'
    stack = Stack(tmp_path / 'run', '/full_disk',
                  nodes=('sim_plant', 'stepper_pfm', 'depth_sensor', 'dmc_controller',
                         'trajectory_publisher', 'recorder'),
                  sets=[f'recorder.output={bag}', 'recorder.topics=depth winch/pulse_rate filler',
                        f'recorder.on_failure={on_failure}'])
    stacks.append(stack)
    probe = Probe('/full_disk', 'full_disk_probe')
    stacks.append(probe)
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, lambda m: json.loads(m.data))
    command = probe.publisher(Float64, 'depth_command', COMMAND_QOS)
    filler = probe.publisher(String, 'filler', SENSOR_QOS)
    assert probe.wait_for_subscriber(command)
    assert probe.spin_until(lambda: rates, 10.0)
    # The recorder joins a topic that is not the stack's once the graph shows it.
    assert probe.wait_for_subscriber(filler)
    # Some depth is flushed (metadata.yaml is replaced whole: safe to read while written).
    assert probe.spin_until(lambda: _flushed(bag, '/full_disk/depth') > 10, 10.0)
    command.publish(Float64(data=5.0))
    assert probe.spin_until(lambda: last(rates, 0.0) > 500.0, 10.0)
    recorder = stack.processes['recorder']

    def fill():
        filler.publish(String(data='x' * 20000))  # 300 KB fill within a second or two
        return recorder.poll() is not None
    assert probe.spin_until(fill, 20.0)
    exited = len(rates)
    assert recorder.returncode == RECORDING_FAILED
    log = stack.log('recorder')
    assert f'recording stopped: cannot write bag {bag}: [Errno 28] No space left' in log
    assert 'Traceback' not in log
    if on_failure == 'continue':
        assert 'the winch goes on' in log
        # The move goes on without its recorder.
        assert probe.spin_until(lambda: len(rates) > exited + 20, 5.0)
        assert max(v for _, v in rates[exited:]) > 500.0
        assert last(safety, {}).get('state', 'ok') == 'ok'
    else:
        assert re.search(r'winch/stop true sent and acknowledged by [1-9]\d* subscriber', log)
        assert probe.spin_until(lambda: last(rates) == 0.0, 2.0)
        assert probe.spin_until(lambda: last(safety, {}).get('state') == 'operator stop', 2.0)
        stopped = len(rates)
        probe.spin_for(1.0)  # the controller keeps asking; the latch holds
        assert {v for _, v in rates[stopped:]} == {0.0}
        assert 'operator stop: motor stopped' in stack.log('stepper_pfm')
    assert all(stack.processes[name].poll() is None for name in stack.processes
               if name != 'recorder')
    # What was flushed before the disk filled is readable, by rosbags and by mcap.
    kept = read_bag(bag)
    assert len(kept['/full_disk/depth']) > 10
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        count = sum(1 for _ in make_mcap_reader()(stream).iter_messages())
    assert count == sum(len(v) for v in kept.values())


@pytest.fixture
def cast_disk(tmp_path):
    """Mount a 3 MB filesystem (tmpfs) for a recorder's bags; skip where refused."""
    folder = tmp_path / 'bags'
    folder.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=3m', 'tmpfs', str(folder)],
                             capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a small tmpfs here: {mounted.stderr.decode().strip()}')
    yield folder
    subprocess.run(['umount', '--lazy', str(folder)], check=True)


SHORT_CAST = yaml.safe_dump({'segments': [{'depth': 0.2, 'move_time': 1.0, 'hold_time': 0.3},
                                          {'depth': 0.0, 'move_time': 1.0}]})


def test_one_bag_per_cast_in_day_folders_the_oldest_deleted_recording_paused_below_the_floor(
        cast_disk, stacks, tmp_path):
    root = cast_disk
    for day in ('2020-01-01', '2020-01-02'):  # two old casts' bags, 0.2 MB each
        (root / day / '000000-plan1').mkdir(parents=True)
        (root / day / '000000-plan1' / 'old.mcap').write_bytes(b'x' * 200 * 1024)
    stack = Stack(tmp_path / 'run', '/split', nodes=('trajectory_publisher', 'recorder'),
                  sets=[f'recorder.output={root}', 'recorder.split=cast',
                        'recorder.topics=cast_state depth_setpoint', 'recorder.cast_tail=0.5',
                        'recorder.flush_period=0.2', 'recorder.max_total_size=0.25',
                        'recorder.min_free_space=1.0', 'recorder.free_space_margin=0.5'])
    stacks.append(stack)
    probe = Probe('/split', 'split_probe')
    stacks.append(probe)
    states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    plans = probe.publisher(String, 'cast_plan', COMMAND_QOS)
    assert probe.wait_for_subscriber(plans, 15.0)
    log = lambda: stack.log('recorder')  # noqa: E731
    assert probe.spin_until(lambda: 'recording 2 topic(s), one bag per cast' in log(), 10.0)
    # At start the oldest bag went, to keep the 0.25 MB bound; the next one is within it.
    assert not (root / '2020-01-01').exists() and (root / '2020-01-02' / '000000-plan1').exists()
    assert re.search(r'deleted bag \S+/2020-01-01/000000-plan1 \(0\.195 MB\), the oldest', log())

    def cast(plan):
        """Send the short cast; return when it is done (plan ``plan``)."""
        days = {day_folder(time.time())}
        plans.publish(String(data=SHORT_CAST))
        assert probe.spin_until(lambda: last(states, {}).get('plan') == plan and
                                last(states)['state'] == 'done', 15.0), states[-3:]
        return days | {day_folder(time.time())}

    assert probe.spin_until(lambda: states, 10.0)
    for _ in range(5):
        depth.publish(Float64(data=0.0))  # where a plan starts from
        probe.spin_for(0.05)
    days = cast(1)
    # Closed cast_tail after the cast ended; the bag of plan 1 holds that cast, and only it.
    assert probe.spin_until(lambda: 'messages (cast ended, cast_tail 0.5 s)' in log(), 5.0), log()
    first = [p for day in days for p in (root / day).glob('*-plan1-n*')]
    assert len(first) == 1 and re.fullmatch(r'\d{6}-plan1-n\d{6}', first[0].name), first
    recorded = read_bag(first[0])
    cast_states = [json.loads(m.data) for _, m in recorded['/split/cast_state']]
    assert {s['plan'] for s in cast_states} == {1}
    assert [s['state'] for s in cast_states][-1] == 'done'
    assert len(recorded['/split/depth_setpoint']) > 20
    # Below the floor mid-cast: the bag is closed cleanly, readable; the next cast is not
    # recorded; the planner goes on.
    filler = root / 'filler'

    def fill():
        if list(root.glob('*/*-plan2-n*')):
            filler.write_bytes(b'\0' * int(shutil.disk_usage(root).free - 0.6 * 1024 * 1024))
            return True
    plans.publish(String(data=SHORT_CAST))
    assert probe.spin_until(fill, 10.0)
    assert probe.spin_until(lambda: 'messages (free space under min_free_space)' in log(), 5.0)
    assert 'under min_free_space 1 MB; the winch goes on' in log()
    second = next(root.glob('*/*-plan2-n*'))
    assert {json.loads(m.data)['plan'] for _, m in read_bag(second)['/split/cast_state']} \
        == {2}
    assert probe.spin_until(lambda: last(states)['plan'] == 2 and
                            last(states)['state'] == 'done', 15.0)
    cast(3)
    assert probe.spin_until(lambda: 'plan 3 (cast_plan) NOT recorded: free space under '
                            'min_free_space' in log(), 5.0), log()
    assert not list(root.glob('*/*-plan3*'))
    filler.unlink()
    assert probe.spin_until(lambda: 'again: recording starts with the next cast' in log(), 5.0)
    days = cast(4)
    assert probe.spin_until(lambda: log().count('messages (cast ended') == 2, 5.0), log()
    fourth = [p for day in days for p in (root / day).glob('*-plan4-n*')]
    assert len(fourth) == 1
    assert {json.loads(m.data)['plan'] for _, m in read_bag(fourth[0])['/split/cast_state']} \
        == {4}
    assert first[0].exists()  # the bags of this test are within the bound
    assert stack.processes['recorder'].poll() is None
    assert stack.stop()['recorder'] == 0
    assert 'recorder stopped: no bag open' in log() and 'Traceback' not in log()


def _board_stack(stacks, tmp_path, node, board, sets=()):
    """Start ``node`` on the pseudo-terminal of ``board``; return (stack, probe, serve)."""
    namespace = f'/{node}_board'
    stack = Stack(tmp_path / 'run', namespace, nodes=(node,),
                  sets=[f'{node}.port={board.link}', *sets])
    stacks.append(stack)
    probe = Probe(namespace, f'{node}_board_probe')
    stacks.append(probe)
    stacks.append(board)
    last_step = [time.monotonic()]

    def serve(step=lambda: None):
        """Serve the board once (and ``step()`` each 50 ms, the sample period)."""
        board.poll()
        now = time.monotonic()
        if now - last_step[0] >= 0.05:
            if hasattr(board, 'advance'):
                board.advance(now - last_step[0])
            step()
            last_step[0] = now
    return stack, probe, serve


WATER = DepthConverter()


@pytest.mark.parametrize('mode', ['pt', 'raw'])
def test_depth_sensor_takes_only_the_readings_and_prom_it_asked_for(stacks, tmp_path, mode):
    board = SensorBoard(tmp_path / 'sensor', 'raw' if mode == 'pt' else 'pt')  # told at connect
    stack, probe, serve = _board_stack(stacks, tmp_path, 'depth_sensor', board,
                                       [f'depth_sensor.sensor_output={mode}'])
    depths = probe.record(Float64, 'depth', SENSOR_QOS)

    def emit():
        board.emit(WATER.pressure(2.0))
    assert probe.spin_until(lambda: serve(emit) or len(depths) > 40, 20.0)  # past MODE_WAIT
    seen = len(depths)
    # Within the jump limits, so that only the protocol checks can refuse them.
    other = WATER.pressure(2.03)
    coefficients = [COEFFICIENTS[0] + 100] + COEFFICIENTS[1:]  # 0.3 % more sensitive
    foreign_prom = [crc4([0] + coefficients) << 12] + coefficients  # a valid CRC

    def inject():
        emit()
        board.reply('PROM', *(PROM if mode == 'pt' else foreign_prom))  # not asked for
        if mode == 'pt':
            board.reply('RAW', *raw_for(other))
        else:
            board.reply('PT', round(other, 1), 20.0)
    assert probe.spin_until(lambda: serve(inject) or len(depths) > seen + 40, 20.0)
    assert {round(v, 3) for _, v in depths} == {2.0}
    log = stack.log('depth_sensor')
    assert 'PROM refused: not asked for' in log
    wrong = 'RAW' if mode == 'pt' else 'PT'
    assert f'{wrong} reading refused: the board was asked for {mode} readings' in log


@pytest.mark.parametrize('board_limit', [1500.0, 300.0])
def test_stepper_pfm_stops_and_latches_when_the_board_reports_another_rate(
        stacks, tmp_path, board_limit):
    board = StepperBoard(tmp_path / 'stepper', WinchLimits(max_pulse_rate=board_limit))
    # The probe holds the depth still: no stall judged, only the board's reports.
    stack, probe, serve = _board_stack(stacks, tmp_path, 'stepper_pfm', board,
                                       ['stepper_pfm.stall_fraction=0.0'])
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, lambda m: json.loads(m.data))
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    command = probe.publisher(Twist, 'winch/cmd_vel', COMMAND_QOS)
    assert probe.wait_for_subscriber(command)
    down = Twist()
    down.linear.z = -0.3  # 600 Hz at 0.5 mm per pulse

    def drive():
        depth.publish(Float64(data=1.0))
        command.publish(down)
    assert probe.spin_until(lambda: serve(drive) or last(rates, 0.0) == 600.0, 20.0)
    started = len(rates)
    log = 'stepper board: the board reports 300 Hz but was commanded 600 .. 600 Hz'
    if board_limit > 600.0:  # an honest board: it runs on
        assert probe.spin_until(lambda: serve(drive) or len(rates) > started + 40, 10.0)
        assert 'the board reports' not in stack.log('stepper_pfm')
        assert not any(state['latched'] for _, state in safety)
        return
    assert probe.spin_until(lambda: serve(drive) or last(rates) == 0.0, 5.0)
    assert probe.spin_until(lambda: serve(drive) or last(safety, {}).get('latched'), 2.0)
    assert last(safety)['state'] == 'stepper board disagrees'  # not taken for an operator's
    stopped = len(rates)
    assert probe.spin_until(lambda: serve(drive) or len(rates) > stopped + 20, 10.0)
    assert {v for _, v in rates[stopped:]} == {0.0}  # held, though still commanded
    assert board.rate == 0.0
    assert log in stack.log('stepper_pfm') and 'motor stopped and latched' in \
        stack.log('stepper_pfm')
