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

"""The recorder of scripts/start_buoy.sh back after a full disk, through the script itself."""

import errno
import json
from pathlib import Path
import signal
import subprocess

import pytest
from std_msgs.msg import String
from tether_mpc.io.bag import read_bag
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.stack import last
from tether_mpc.stack import Probe
from tether_mpc.stack import processes_of
from tether_mpc.stack import ros_env
from tether_mpc.stack import scaled
import yaml

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
CAST = yaml.safe_dump({'segments': [{'depth': 0.2, 'move_time': 1.0, 'hold_time': 2.0},
                                    {'depth': 0.0, 'move_time': 1.0}]})
EXITED = 'start_buoy: recorder exited with status 3: a bag could not be written'
AGAIN = 'start_buoy: recorder started again'


def _fill(folder):
    """Fill the disk of ``folder`` to the last byte with a file; return the file."""
    filler = folder / 'filler'
    with open(filler, 'wb', buffering=0) as stream:
        chunk = 64 * 1024
        while chunk:
            try:
                stream.write(b'\0' * chunk)
            except OSError as error:
                assert error.errno == errno.ENOSPC
                chunk //= 2
    return filler


def _bags(root):
    return {p for p in root.glob('*/*-plan*-n*') if p.is_dir()}


def test_start_buoy_starts_the_recorder_again_once_a_full_disk_has_room(stacks, tmp_path):
    out = tmp_path / 'buoy'
    root = out / 'bags'
    root.mkdir(parents=True)
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=3m', 'tmpfs', str(root)],
                             capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a small tmpfs here: {mounted.stderr.decode().strip()}')
    output = tmp_path / 'start_buoy.out'
    with open(output, 'w') as stream:
        script = subprocess.Popen(
            ['bash', str(ROOT / 'scripts' / 'start_buoy.sh'), '--out', str(out),
             '--namespace', 'refill', '--no-mission', '--recorder-retry', '2',
             '--set', 'recorder.min_free_space=0', '--set', 'recorder.flush_period=0.2',
             '--set', 'recorder.cast_tail=0.5'],
            env=ros_env(), stdout=stream, stderr=subprocess.STDOUT)
    try:
        _run(stacks, script, output, out, root)
    finally:
        if script.poll() is None:
            script.send_signal(signal.SIGINT)
            try:
                script.wait(timeout=scaled(60))
            except subprocess.TimeoutExpired:
                script.kill()
        for pid in processes_of(out):  # nothing of this test runs on into the next one
            subprocess.run(['kill', '-KILL', str(pid)])
        subprocess.run(['umount', '--lazy', str(root)], check=True)


def _run(stacks, script, output, out, root):
    said = lambda: output.read_text()  # noqa: E731
    log = lambda: (out / 'logs' / 'recorder.log').read_text()  # noqa: E731
    probe = Probe('/refill', 'refill_probe')
    stacks.append(probe)
    states = probe.record(String, 'cast_state', LATCHED_QOS, lambda m: json.loads(m.data))
    plans = probe.publisher(String, 'cast_plan', COMMAND_QOS)
    assert probe.spin_until(lambda: 'start_buoy: running' in said(), 40.0), said()
    assert probe.wait_for_subscriber(plans, 15.0)
    assert probe.spin_until(lambda: 'one bag per cast' in log(), 10.0), log()
    assert probe.spin_until(lambda: states, 15.0)

    # The disk filled to the last byte mid-cast: the recorder exits 3, the script says so.
    plans.publish(String(data=CAST))
    assert probe.spin_until(lambda: _bags(root), 10.0), log()
    first = _bags(root)
    filler = _fill(root)
    assert probe.spin_until(lambda: EXITED in said(), 10.0), said() + log()
    assert 'recording stopped: cannot' in log() and '[Errno 28] No space left' in log()
    assert 'the recorder starts again in 2 s' in said()
    assert AGAIN not in said()
    assert script.poll() is None  # the winch goes on without it

    # Room again: started again by the script (said once), the next cast recorded.
    filler.unlink()
    assert probe.spin_until(lambda: AGAIN in said(), 10.0), said()
    assert probe.spin_until(lambda: log().count('one bag per cast') == 2, 15.0), log()
    assert probe.spin_until(lambda: last(states, {}).get('plan') == 1 and
                            last(states)['state'] == 'done', 15.0), states[-3:]
    plans.publish(String(data=CAST))
    assert probe.spin_until(lambda: last(states, {}).get('plan') == 2 and
                            last(states)['state'] == 'done', 15.0), states[-3:]
    assert probe.spin_until(lambda: 'messages (cast ended' in log(), 5.0), log()
    new = _bags(root) - first
    assert new, log()
    recorded = [read_bag(bag) for bag in new]
    plans_in = {json.loads(m.data)['plan'] for bag in recorded
                for _, m in bag.get('/refill/cast_state', [])}
    assert 2 in plans_in, plans_in
    assert said().count(EXITED) == 1 and said().count(AGAIN) == 1, said()
    assert log().count('recording stopped: cannot') == 1, log()
    assert 'Traceback' not in log()
    script.send_signal(signal.SIGINT)
    assert script.wait(timeout=scaled(60)) == 130, said()
