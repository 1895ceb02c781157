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
MS5837 would) and, for evaluation only, ``sim/true_depth`` (std_msgs/Float64, m, down, below
the mean sea surface). Like a real motor driver it stops when pulse rates stop coming for
``rate_timeout``. Displacement times count from the start of the first cast (from
``cast_state``). With ``imu_period`` above 0 it also publishes the buoy's IMU every
``imu_period`` on ``buoy/imu`` (sensor_msgs/Imu: ``linear_acceleration`` in m/s^2, REP-103 z up,
the specific force with gravity, noise and a drifting bias; no orientation or angular rate), in
a swell (``wave_height`` above 0) heaving with the waves.
"""

import math

from sensor_msgs.msg import FluidPressure
from sensor_msgs.msg import Imu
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
from ..core.sea import BuoyImu
from ..core.sea import ImuSettings
from ..core.sea import Sea
from ..core.sea import SeaSettings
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
                                node.sample_period, self.settings[SeaSettings])
        self.water = DepthConverter(self.settings[DepthSettings])
        self.rate = 0.0
        self.rate_watch = Watchdog(node.rate_timeout)
        self.last_tick = None
        # A tick later than this is taken as a pause of the process, not as travel.
        self.longest_step = 5.0 * node.sample_period
        self.events_aligned = False
        self.frame_id = self.settings[DepthSettings].sensor_frame
        plant = self.settings[PlantSettings]
        # Quantising to a resolution q adds a uniform error of variance q^2 / 12.
        noise_pa = math.hypot(plant.noise_std, plant.sensor_resolution / math.sqrt(12.0)) \
            * self.water.pascal_per_metre
        self.variance = noise_pa ** 2
        self.pressure_pub = self.create_publisher(FluidPressure, 'pressure', SENSOR_QOS)
        self.true_depth_pub = self.create_publisher(Float64, 'sim/true_depth', SENSOR_QOS)
        self.create_subscription(Float64, 'winch/pulse_rate', self.on_pulse_rate, SENSOR_QOS)
        self.create_subscription(String, 'cast_state', self.on_cast_state, LATCHED_QOS)
        self.create_timer(node.sample_period, self.tick)
        imu = self.settings[ImuSettings]
        self.imu = None
        if imu.imu_period > 0.0:
            # In calm water the IMU still reads gravity, its bias and its noise.
            self.imu = BuoyImu(imu, self.plant.sea or Sea(SeaSettings()))
            self.imu_pub = self.create_publisher(Imu, 'buoy/imu', SENSOR_QOS)
            self.last_imu = None
            self.create_timer(imu.imu_period, self.publish_imu)
        sea = self.settings[SeaSettings]
        if self.plant.sea is not None:
            self.get_logger().info(
                f'swell: Hs {sea.wave_height:g} m, Tp {sea.wave_period:g} s, gamma '
                f'{sea.wave_peak_enhancement:g}, {sea.wave_components} components')
        if self.imu is not None:
            self.get_logger().info(f'buoy IMU every {imu.imu_period:g} s, noise '
                                   f'{imu.imu_noise_std:g} m/s^2, bias {imu.imu_bias:g} m/s^2')
        drum = (f'drum layers from {plant.drum_core_diameter:g} m core, '
                f'{plant.drum_cable_diameter:g} m cable, {plant.drum_width:g} m wide'
                if plant.drum_core_diameter > 0.0 else 'no drum layers')
        self.get_logger().info(
            f'simulated winch: {plant.gain:g} m/pulse ({drum}, {plant.cable_length:g} m of '
            f'cable), lag {plant.lag:g} s, backlash {plant.backlash_pulses:g} pulses, noise '
            f'{plant.noise_std:g} m, sensor delay {plant.sensor_delay:g} s, resolution '
            f'{plant.sensor_resolution:g} m, cable angle {plant.cable_angle_deg:g} deg '
            f'{plant.cable_angle_deg_per_m:+g} deg/m, {len(plant.displacement_times)} '
            f'displacement(s), sampling every {node.sample_period:g} s')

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
        # The offline simulator's imu_lead for the same run (the swell and the IMU start here).
        self.get_logger().info(f'the cast starts at plant time {self.plant.event_origin:.3f} s')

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

    def publish_imu(self):
        now = now_seconds(self)
        dt = 0.0 if self.last_imu is None else max(0.0, now - self.last_imu)
        self.last_imu = now
        # The sea's time is the plant's, advanced at each tick: the IMU reads it as of now.
        since_tick = 0.0 if self.last_tick is None else min(max(0.0, now - self.last_tick),
                                                            self.longest_step)
        message = Imu()
        message.header.stamp = self.get_clock().now().to_msg()
        message.header.frame_id = 'buoy_imu'
        message.orientation_covariance[0] = -1.0  # no orientation (sensor_msgs/Imu)
        message.angular_velocity_covariance[0] = -1.0
        message.linear_acceleration.z = self.imu.read(self.plant.sea_time + since_tick, dt)
        variance = self.imu.settings.imu_noise_std ** 2
        message.linear_acceleration_covariance[0] = variance
        message.linear_acceleration_covariance[4] = variance
        message.linear_acceleration_covariance[8] = variance
        self.imu_pub.publish(message)


def main(args=None):
    """Entry point of ``ros2 run tether_mpc sim_plant``."""
    return run(SimPlantNode, args)
