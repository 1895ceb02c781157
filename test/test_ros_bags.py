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

"""Recording and replaying the running stack (real node processes over DDS)."""

import signal
import time

import pytest
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64
from test_bags import make_mcap_reader
from tether_mpc.io.bag import read_bag
from tether_mpc.nodes.qos import deep
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import Probe
from tether_mpc.stack import Stack

pytestmark = pytest.mark.ros


def _record(stacks, folder, namespace, seconds, storage='mcap'):
    """Run sim_plant and depth_sensor with a recorder; return (stack, bag folder)."""
    bag = folder / 'bag'
    stack = Stack(folder, namespace, nodes=('recorder', 'sim_plant', 'depth_sensor'),
                  sets=[f'recorder.output={bag}', f'recorder.storage={storage}',
                        'recorder.topics=pressure depth sim/true_depth'])
    stacks.append(stack)
    probe = Probe(namespace, 'bag_probe')
    stacks.append(probe)
    seen = probe.record(Float64, 'depth', SENSOR_QOS)
    assert probe.spin_until(lambda: len(seen) > 10, 15.0)
    probe.spin_for(seconds)
    return stack, bag


def test_a_recorder_killed_with_sigkill_leaves_a_bag_that_opens_with_all_but_the_last_second(
        stacks, tmp_path):
    make_mcap_reader()  # a second reader checks the bag: skipped first without it
    stack, bag = _record(stacks, tmp_path, '/kill_test', 3.0)
    killed = time.time()
    stack.kill('recorder', signal.SIGKILL)
    messages = read_bag(bag)
    pressure = messages['/kill_test/pressure']
    assert len(pressure) > 40
    # Flushed every second: what is lost is at most the last second (and a little for the
    # flush itself).
    assert killed - pressure[-1][0] < 1.0 + 0.2
    with open(next(bag.glob('*.mcap')), 'rb') as stream:  # an independent MCAP reader
        count = sum(1 for _ in make_mcap_reader()(stream).iter_messages())
    assert count == sum(len(v) for v in messages.values())


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_recorded_run_replays_the_same_messages_with_their_timing(stacks, tmp_path, storage):
    stack, bag = _record(stacks, tmp_path / 'rec', '/rec', 2.0, storage)
    assert stack.stop()['recorder'] == 0
    assert 'closed' in stack.log('recorder')
    recorded = read_bag(bag)['/rec/pressure']
    # Replay the recorded pressure into a fresh depth_sensor in another namespace. The probe
    # listens first; the player waits until the probe and the depth_sensor listen, then 3 s
    # more: a best-effort reader drops what comes before it has itself matched the writer,
    # and on a loaded machine that side of discovery can lag by seconds.
    probe = Probe('/play', 'play_probe')
    stacks.append(probe)
    played = probe.record(FluidPressure, 'pressure', deep(SENSOR_QOS),
                          lambda m: (m.header.stamp.sec, m.header.stamp.nanosec,
                                     m.fluid_pressure))
    depths = probe.record(Float64, 'depth', deep(SENSOR_QOS))
    replay = Stack(tmp_path / 'play', '/play', nodes=('depth_sensor', 'player'),
                   sets=[f'player.bag={bag}', 'player.topics=/rec/pressure',
                         'player.remap=/rec/pressure:=pressure', 'player.start_delay=3.0',
                         'player.wait_for_subscribers=2'])  # the probe, the depth_sensor
    stacks.append(replay)
    assert probe.spin_until(lambda: replay.processes['player'].poll() is not None, 30.0)
    assert replay.processes['player'].returncode == 0
    probe.spin_for(0.3)
    sent = [(m.header.stamp.sec, m.header.stamp.nanosec, m.fluid_pressure) for _, m in recorded]
    values = [v for _, v in played]
    # The player sent every recorded message; best-effort delivery to the probe on a loaded
    # machine may drop one, so what arrived is the recording in order, with at most one gap.
    assert f'played {len(sent)} messages' in replay.log('player')
    remaining = iter(sent)
    assert all(value in remaining for value in values)  # in order, nothing added
    assert len(values) >= len(sent) - 1, f'{len(values)} of {len(sent)} arrived'
    gaps = [b[0] - a[0] for a, b in zip(played, played[1:])]
    recorded_gaps = [b[0] - a[0] for a, b in zip(recorded, recorded[1:])]
    assert sum(gaps) == pytest.approx(sum(recorded_gaps), abs=0.1)
    # The fresh depth_sensor took the replayed readings (best-effort delivery on a loaded
    # machine may drop one or two on the way to it or back).
    assert len(depths) >= len(sent) - 2, f'{len(depths)} depths from {len(sent)} pressures'
