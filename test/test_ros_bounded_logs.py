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

"""stepper_pfm idle at the surface, asked to reel in 10 times a second: its log stays bounded."""

import json
import time

from geometry_msgs.msg import Twist
import pytest
from std_msgs.msg import Float64
from std_msgs.msg import String
from tether_mpc.core.safety import SURFACE
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import Probe
from tether_mpc.stack import Stack

pytestmark = pytest.mark.ros


def test_holds_at_the_surface_ten_times_a_second_are_one_line_not_one_each(stacks, tmp_path):
    # As the controller does idle at the surface at sea: reel in, held at the surface margin,
    # released, again, about 10 times a second (the soak: a line every 2 s before).
    stack = Stack(tmp_path / 'run', '/edges', nodes=('stepper_pfm',),
                  sets=['/**.surface_margin=0.2'])
    stacks.append(stack)
    probe = Probe('/edges', 'edges_probe')
    stacks.append(probe)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, lambda m: json.loads(m.data))
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    command = probe.publisher(Twist, 'winch/cmd_vel', COMMAND_QOS)
    assert probe.wait_for_subscriber(command, 15.0)
    log = lambda: stack.log('stepper_pfm')  # noqa: E731
    assert probe.spin_until(lambda: 'stops after' in log(), 10.0), log()
    held = lambda m: m.get('state') == SURFACE  # noqa: E731

    def settled():
        """Depth and a still command until winch/safety says ok (the start's lines said)."""
        depth.publish(Float64(data=0.0))
        command.publish(Twist())
        return bool(safety) and safety[-1][1].get('state') == 'ok'
    assert probe.spin_until(settled, 10.0), safety[-3:]
    lines_before = len(log().splitlines())
    changes = []
    start = time.monotonic()
    ticks = 0

    def step():
        """Depth at the surface 20 times a second, reel in (0.05 s) then nothing (0.05 s)."""
        nonlocal ticks
        due = start + ticks * 0.05
        if time.monotonic() < due:
            return False
        depth.publish(Float64(data=0.0))
        reel = Twist()
        reel.linear.z = 0.02 if ticks % 2 == 0 else 0.0  # up: reel in, then stop
        command.publish(reel)
        ticks += 1
        if safety and (not changes or held(safety[-1][1]) != changes[-1]):
            changes.append(held(safety[-1][1]))
        return ticks >= 300  # 15 s: 150 holds asked

    assert probe.spin_until(step, 30.0)
    holds = sum(1 for _, m in safety if held(m))
    text = log()
    added = text.splitlines()[lines_before:]
    assert holds >= 30, (holds, safety[-3:])  # the holds did come and go (winch/safety)
    assert changes.count(True) >= 10, changes
    # One line for the run of holds (when it started), nothing for each hold.
    assert sum(f'motor held: {SURFACE}' in line for line in added) == 1, added
    assert len(added) <= 3, added  # without the episodes: 150, or 8 throttled
    assert 'repeats are counted, not logged' in text
