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
A restart the stepper cannot trust, over real DDS: its state file cut short.

``stepper_pfm`` starts with a ``stepper_pfm.json`` cut short in its ``state_dir``: it says the
state was refused, holds paying out (``cable out unknown``) while reeling in moves, and takes
its count again once the payload is seen at the surface. Its depth comes from ``depth_sensor``,
which starts from its stored tare instead of ``tare_at_start`` (which would take the payload's
depth as the surface, and so free the payout at once). It starts node processes; marked ``ros``.
"""

import json

from geometry_msgs.msg import Twist
import pytest
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64
from std_msgs.msg import String
from tether_mpc.core.restart import parse_stepper_state
from tether_mpc.core.safety import CABLE_UNKNOWN
from tether_mpc.io.state_store import read_state
from tether_mpc.io.state_store import write_state
from tether_mpc.nodes.qos import COMMAND_QOS
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import last

pytestmark = pytest.mark.ros

RHO_G = 1029.0 * 9.80665   # Pa/m, the shipped fluid_density and gravity
SURFACE = 100500.0         # Pa, the tare kept by depth_sensor


def test_a_state_file_cut_short_holds_paying_out_until_the_payload_is_at_the_surface(
        start_stack, tmp_path):
    """The probe is the pressure sensor and the controller."""
    state_dir = tmp_path / 'state'
    path = state_dir / 'stepper_pfm.json'
    write_state(path, {'cable_out': 3.0, 'latches': [], 'cable_out_known': True,
                       'clean': False, 'utc': 1.8e9})
    path.write_bytes(path.read_bytes()[:40])  # a power cut in the middle of a write
    write_state(state_dir / 'depth_sensor.json', {'surface_pressure': SURFACE, 'utc': 1.8e9})
    stack, probe = start_stack('/restart_cut', nodes=('stepper_pfm', 'depth_sensor'),
                               sets=[f'stepper_pfm.state_dir={state_dir}',
                                     f'depth_sensor.state_dir={state_dir}',
                                     'depth_sensor.tare_at_start=true',
                                     'stepper_pfm.max_depth=10.0'])
    rates = probe.record(Float64, 'winch/pulse_rate', SENSOR_QOS)
    cable = probe.record(Float64, 'winch/cable_out', SENSOR_QOS)
    safety = probe.record(String, 'winch/safety', LATCHED_QOS, lambda m: json.loads(m.data))
    cmd_vel = probe.publisher(Twist, 'winch/cmd_vel', COMMAND_QOS)
    depths = probe.record(Float64, 'depth', SENSOR_QOS)
    pressure = probe.publisher(FluidPressure, 'pressure', SENSOR_QOS)
    assert probe.wait_for_subscriber(cmd_vel, 15.0) and probe.wait_for_subscriber(pressure)
    depth = [3.0]

    def command(speed):
        message = Twist()
        message.linear.z = speed  # m/s, positive up
        pressure.publish(FluidPressure(fluid_pressure=SURFACE + depth[0] * RHO_G))
        cmd_vel.publish(message)
        probe.spin_for(0.05)

    # Paying out (down): held at 0 Hz, and winch/safety says why.
    assert probe.spin_until(lambda: command(-0.2) or CABLE_UNKNOWN in last(
        safety, {}).get('holds', ()), 10.0)
    for _ in range(10):
        command(-0.2)
    assert {rate for _, rate in rates[-8:]} == {0.0}
    assert not last(safety)['latched'] and CABLE_UNKNOWN in last(safety)['holds']
    assert last(depths) == pytest.approx(3.0)  # the stored tare, not one taken at 3 m
    assert 'from the tare kept' in stack.log('depth_sensor')
    # Counting from the most that can be out (max_depth 10 m): no tare, no payout on a guess.
    assert last(cable) == pytest.approx(10.0)
    log = stack.log('stepper_pfm')
    assert 'refused' in log and 'not JSON' in log and 'cable out UNKNOWN' in log
    assert (state_dir / 'stepper_pfm.json.bad').exists()
    kept, problem = read_state(path)
    assert problem is None and parse_stepper_state(kept)[2] is False  # unknown, kept as such
    # Reeling in (up) moves.
    assert probe.spin_until(lambda: command(0.2) or last(rates) < -100.0, 5.0)
    # Seen at the surface: the count starts again from the measured depth, and payout is free.
    depth[0] = 0.02
    assert probe.spin_until(lambda: command(-0.2) or last(rates) > 100.0, 5.0)
    assert last(safety)['holds'] == [] and last(cable) < 0.5
    assert 'at the surface' in stack.log('stepper_pfm')
    kept, _ = read_state(path)
    assert parse_stepper_state(kept)[2] is True
