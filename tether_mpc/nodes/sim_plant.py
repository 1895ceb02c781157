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
``sim_plant``: the simulated winch, tether and water, in place of the hardware.

Subscribes ``winch/pulse_rate`` (std_msgs/Float64, Hz, positive paying out) and runs the core
plant every ``sample_period``; publishes ``pressure`` (sensor_msgs/FluidPressure, Pa, as the
MS5837 would) and, for evaluation only, ``sim/true_depth`` (std_msgs/Float64, m, down). Like a
real motor driver it stops when pulse rates stop coming for ``rate_timeout``. Displacement times
count from the start of the first cast (from ``cast_state``).
"""

import math

from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64
from std_msgs.msg import String

from .clock import now_seconds
from .process import run
from .qos import LATCHED_QOS
from .qos import SENSOR_QOS
from .settings_node import SettingsNode
from ..core.cast_state import parse_cast_state
from ..core.ms5837 import DepthConverter
from ..core.ms5837 import DepthSettings
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import PlantNodeSettings
from ..core.plant import PlantSettings
from ..core.plant import WinchPlant
from ..core.settings import WinchLimits
from ..core.supervision import Watchdog


class SimPlantNode(SettingsNode):
    """The core plant on a timer, speaking the hardware's topics."""

    NAME = 'sim_plant'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        node = self.settings[PlantNodeSettings]
        self.plant = WinchPlant(self.settings[PlantSettings], self.settings[WinchLimits],
                                node.sample_period)
        self.water = DepthConverter(self.settings[DepthSettings])
        self.rate = 0.0
        self.rate_watch = Watchdog(node.rate_timeout)
        self.last_tick = None
        # A tick later than this is taken as a pause of the process, not as travel.
        self.longest_step = 5.0 * node.sample_period
        self.events_aligned = False
        self.frame_id = self.settings[DepthSettings].sensor_frame
        noise_pa = self.settings[PlantSettings].noise_std * self.water.pascal_per_metre
        self.variance = noise_pa ** 2
        self.pressure_pub = self.create_publisher(FluidPressure, 'pressure', SENSOR_QOS)
        self.true_depth_pub = self.create_publisher(Float64, 'sim/true_depth', SENSOR_QOS)
        self.create_subscription(Float64, 'winch/pulse_rate', self.on_pulse_rate, SENSOR_QOS)
        self.create_subscription(String, 'cast_state', self.on_cast_state, LATCHED_QOS)
        self.create_timer(node.sample_period, self.tick)
        plant = self.settings[PlantSettings]
        self.get_logger().info(
            f'simulated winch: {plant.gain:g} m/pulse, lag {plant.lag:g} s, noise '
            f'{plant.noise_std:g} m, cable angle {plant.cable_angle_deg:g} deg, '
            f'{len(plant.displacement_times)} displacement(s), sampling every '
            f'{node.sample_period:g} s')

    def on_pulse_rate(self, message):
        if not math.isfinite(message.data):
            # A driver board would not take it either: the motor stops.
            self.warnings.warn('rate', f'winch/pulse_rate {message.data!r} refused: stopping '
                                       'the simulated motor')
            self.rate = 0.0
            return
        self.rate = message.data  # the plant's own motor limits hold it within the winch's
        self.rate_watch.feed(now_seconds(self))

    def on_cast_state(self, message):
        if self.events_aligned:
            return
        try:
            state = parse_cast_state(message.data)
        except ValueError as error:
            self.warnings.warn('cast_state', f'cast_state refused: {error}')
            return
        if 'plan_start' not in state:
            return  # no plan yet
        self.plant.event_origin = self.plant.time + (state['plan_start'] - now_seconds(self))
        self.events_aligned = True

    def tick(self):
        now = now_seconds(self)
        if self.rate_watch.expired(now) and self.rate != 0.0:
            self.get_logger().warning('no winch/pulse_rate: the simulated driver stops the motor')
            self.rate = 0.0
        # Step by the time that really passed: the executor skips late timer periods, and a
        # plant that lost them would move less per second than the winch it stands for.
        elapsed = self.plant.period if self.last_tick is None else now - self.last_tick
        self.last_tick = now
        if elapsed <= 0.0:
            return
        measured = self.plant.step(self.rate, min(elapsed, self.longest_step))
        message = FluidPressure()
        message.header.stamp = self.get_clock().now().to_msg()
        message.header.frame_id = self.frame_id
        message.fluid_pressure = self.water.pressure(measured)
        message.variance = self.variance
        self.pressure_pub.publish(message)
        self.true_depth_pub.publish(Float64(data=self.plant.depth))


def main(args=None):
    """Entry point of ``ros2 run tether_mpc sim_plant``."""
    return run(SimPlantNode, args)
