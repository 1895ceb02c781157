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
``trajectory_publisher``: where the payload should be, now and over the coming seconds.

Publishes ``depth_setpoint`` (std_msgs/Float64, m, positive down) every ``publish_period``,
``depth_setpoint_preview`` (std_msgs/Float64MultiArray: the setpoints from now on, one every
``publish_period``, for ``preview_time``) every ``preview_period`` and at once on a new plan, and
``cast_state`` (std_msgs/String, JSON, latched) whenever the phase
changes. Takes ``depth_command`` (std_msgs/Float64: a new target depth, m) and ``cast_plan``
(std_msgs/String: a cast plan in YAML); either replaces what runs, continuing smoothly from the
setpoint's current depth and speed. Anything refused changes nothing. Until there is a plan it
publishes no setpoint (the controller then holds the winch still).
"""

import json
import math

from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String

from .common import COMMAND_QOS
from .common import LATCHED_QOS
from .common import now_seconds
from .common import preview_message
from .common import run
from .common import SENSOR_QOS
from .common import SettingsNode
from .common import StartupError
from ..core.settings import DepthEnvelope
from ..core.supervision import PublisherSettings
from ..core.trajectory import CastPlanError
from ..core.trajectory import move_plan
from ..core.trajectory import plan_from
from ..core.trajectory import Trajectory
from ..core.trajectory import WAITING
from ..params import load_cast
from ..params import parse_cast


class TrajectoryPublisherNode(SettingsNode):
    """Cast plans and depth commands to a setpoint stream."""

    NAME = 'trajectory_publisher'

    def __init__(self):
        super().__init__()
        publisher = self.settings[PublisherSettings]
        self.trajectory = None
        self.plan_number = 0
        self.plan_source = ''
        self.measured_depth = None
        self._state = None
        self._pending = None  # [plan, source, start time or None]: cast_file waiting to start
        self._last_preview = -math.inf
        if publisher.cast_file:
            try:
                plan = load_cast(publisher.cast_file)
                self._trajectory_for(plan)  # refuse a bad file before starting
            except CastPlanError as error:
                raise StartupError(f'{self.NAME}: cast_file: {error}') from None
            self._pending = [plan, publisher.cast_file, None]
        self.setpoint_pub = self.create_publisher(Float64, 'depth_setpoint', COMMAND_QOS)
        self.preview_pub = self.create_publisher(Float64MultiArray, 'depth_setpoint_preview',
                                                 COMMAND_QOS)
        self.state_pub = self.create_publisher(String, 'cast_state', LATCHED_QOS)
        self._depth_subscription = None
        self._listen_to_depth(True)
        self.create_subscription(Float64, 'depth_command', self.on_depth_command, COMMAND_QOS)
        self.create_subscription(String, 'cast_plan', self.on_cast_plan, COMMAND_QOS)
        self.create_timer(publisher.publish_period, self.tick)
        self._publish_state(now_seconds(self))
        self.get_logger().info(
            f'setpoints every {publisher.publish_period:g} s, depth range 0 .. '
            f'{self.settings[DepthEnvelope].max_depth:g} m'
            + (f'; cast {publisher.cast_file} in {publisher.start_delay:g} s'
               if publisher.cast_file else '; waiting for depth_command or cast_plan'))

    def _trajectory_for(self, plan, start_time=0.0):
        return Trajectory.from_settings(plan, self.settings, start_time)

    def _listen_to_depth(self, listen):
        """Hear the depth only while idle: a running plan is its own starting point."""
        if listen and self._depth_subscription is None:
            self.measured_depth = None
            self._depth_subscription = self.create_subscription(Float64, 'depth', self.on_depth,
                                                                SENSOR_QOS)
        elif not listen and self._depth_subscription is not None:
            self.destroy_subscription(self._depth_subscription)
            self._depth_subscription = None

    def on_depth(self, message):
        self.measured_depth = message.data

    def _current(self, now):
        """Return ``(depth, speed)`` a new plan starts from, or None if nothing is known."""
        if self.trajectory is not None:
            return self.trajectory.setpoint(now), self.trajectory.speed(now)
        if self.measured_depth is None or not math.isfinite(self.measured_depth):
            return None
        top = self.settings[DepthEnvelope].max_depth
        return min(max(self.measured_depth, 0.0), top), 0.0

    def begin(self, plan, source, command=None, now=None):
        """Start ``plan`` (or a move to depth ``command``) now; return an error text or None."""
        now = now_seconds(self) if now is None else now
        current = self._current(now)
        if current is None:
            return 'no depth reading yet, so there is nowhere to start from'
        depth, speed = current
        if command is not None:
            plan = move_plan(depth, command, start_speed=speed)
        else:
            led_in = plan_from(plan, depth, speed)
            if led_in is not plan:
                try:
                    self._trajectory_for(plan)  # errors name the sender's segments, not ours
                except CastPlanError as error:
                    return str(error)
            plan = led_in
        try:
            trajectory = self._trajectory_for(plan, now)
        except CastPlanError as error:
            return str(error)
        self.trajectory = trajectory
        self._last_preview = -math.inf  # the controller needs the new plan now
        self._listen_to_depth(False)
        self.plan_number += 1
        self.plan_source = source
        self.get_logger().info(
            f'plan {self.plan_number} ({source}): {len(trajectory.segments)} segment(s) from '
            f'{depth:.3f} m to {trajectory.final_depth:.3f} m in {trajectory.duration:.1f} s')
        self._publish_state(now)
        return None

    def on_depth_command(self, message):
        target = message.data
        top = self.settings[DepthEnvelope].max_depth
        if not (math.isfinite(target) and 0.0 <= target <= top):
            why = f'outside 0 .. {top:g} m' if math.isfinite(target) else 'not a number'
            self.get_logger().warning(f'depth_command {target!r} m refused: {why}; nothing '
                                      'changed')
            return
        error = self.begin(None, f'depth_command {target:g} m', command=target)
        if error:
            self.get_logger().warning(f'depth_command {target:g} m refused: {error}')

    def on_cast_plan(self, message):
        try:
            plan = parse_cast(message.data)
        except CastPlanError as error:
            self.get_logger().warning(f'cast_plan refused: {error}; nothing changed')
            return
        error = self.begin(plan, 'cast_plan')
        if error:
            self.get_logger().warning(f'cast_plan refused: {error}; nothing changed')

    def tick(self):
        now = now_seconds(self)
        self._schedule_pending(now)
        if self._pending is not None and self._pending[2] is not None and now >= self._pending[2]:
            plan, source, _ = self._pending
            error = self.begin(plan, source, now=now)
            if error is None:
                self._pending = None
            else:
                self.get_logger().warning(f'cast {source} not started yet: {error}',
                                          throttle_duration_sec=2.0)
        if self.trajectory is None:
            return
        publisher = self.settings[PublisherSettings]
        self.setpoint_pub.publish(Float64(data=self.trajectory.setpoint(now)))
        if now - self._last_preview >= publisher.preview_period * 0.999:
            self.publish_preview(now)
        self._publish_state(now)

    def publish_preview(self, now):
        publisher = self.settings[PublisherSettings]
        period = publisher.publish_period
        count = int(math.ceil(publisher.preview_time / period))
        values = self.trajectory.preview(now - period, period, count + 1)  # now, now + period..
        self.preview_pub.publish(preview_message(values, period))
        self._last_preview = now

    def _schedule_pending(self, now):
        """Fix the cast_file's start once enough subscribers listen to the preview."""
        if self._pending is None or self._pending[2] is not None:
            return
        publisher = self.settings[PublisherSettings]
        listening = self.preview_pub.get_subscription_count()
        if listening >= publisher.wait_for_subscribers:
            self._pending[2] = now + publisher.start_delay
            self.get_logger().info(f'{listening} subscriber(s) on the preview: the cast starts '
                                   f'in {publisher.start_delay:g} s')
        else:
            self.get_logger().info(
                f'waiting for {publisher.wait_for_subscribers} subscriber(s) on '
                f'depth_setpoint_preview before the cast ({listening} so far)',
                throttle_duration_sec=5.0)

    def _publish_state(self, now):
        trajectory = self.trajectory
        if trajectory is None:
            state = {'state': WAITING, 'segment': 0, 'segments': 0, 'plan': 0}
        else:
            phase, segment = trajectory.phase(now)
            current = trajectory.segments[max(segment, 1) - 1]
            state = {'state': phase, 'segment': segment, 'segments': len(trajectory.segments),
                     'plan': self.plan_number, 'source': self.plan_source,
                     'target_depth': current.depth, 'hold_start': current.hold_start,
                     'hold_end': current.end_time, 'plan_start': trajectory.start_time,
                     'plan_end': trajectory.end_time}
        key = (state['state'], state['segment'], state['plan'])
        if key == self._state:
            return
        self._state = key
        state['time'] = now
        self.state_pub.publish(String(data=json.dumps(state)))
        self.get_logger().info(f'cast state: {state["state"]} segment {state["segment"]}/'
                               f'{state["segments"]} (plan {state["plan"]})')


def main(args=None):
    """Entry point of ``ros2 run tether_mpc trajectory_publisher``."""
    return run(TrajectoryPublisherNode, args)
