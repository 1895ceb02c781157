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
``dmc_controller``: depth and setpoints in, winch speed out.

Subscribes ``depth`` (std_msgs/Float64, m, down) and ``depth_setpoint_preview`` (the trajectory
publisher's preview); steps the DMC
estimator and controller on each depth reading (at most once per ``control_period``) and
publishes ``winch/cmd_vel`` (geometry_msgs/Twist: linear.z = payload vertical speed, m/s,
REP-103 positive up). With no fresh depth or setpoint it commands zero and says so; when they
return it restarts the estimator from the measured depth, without a jump. While the stepper's
safety layer holds the motor still (``winch/safety``, latched) or a second node publishes
``depth``, ``depth_setpoint_preview`` or ``winch/safety`` (the graph is asked twice a second),
it also commands zero, and restarts from the measured depth at rest when that ends. A
malformed input is refused with a throttled warning. ``controller_status`` (std_msgs/String,
JSON, latched) tells its state, QP counters and, in ``dmc`` mode, the model's depth per pulse as
learned online (``model_gain_m_per_pulse``; ``gain_frozen`` while the winch is still, slow or
held by ``winch/safety``, when nothing is learned).

In ``dmc`` mode with ``heave_compensation`` it also subscribes ``buoy/imu`` (sensor_msgs/Imu,
``linear_acceleration.z`` in m/s^2, REP-103 up, gravity included) and, once the heave model
is warm (``heave_warmup``) and while the IMU is fresh (``imu_timeout``), controls the cable's
depth instead of the pressure's: it feeds the estimator the measured depth with the heave put
back and the wave's dynamic pressure taken out, and the controller the setpoints plus the
predicted heave (:class:`~tether_mpc.core.heave.HeaveCompensator`); when the compensation
starts or stops it restarts the estimator from the new measurement. A malformed or out of order
IMU message is refused with a throttled warning; ``controller_status`` says whether it
compensates (``heave_compensation``) and the heave estimate (``heave_m``, up).
"""

import json
import math

from geometry_msgs.msg import Twist
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String

from .clock import now_seconds
from .preview import preview_from_message
from .process import run
from .qos import COMMAND_QOS
from .qos import LATCHED_QOS
from .qos import SENSOR_QOS
from .settings_node import SettingsNode
from ..core import dmc
from ..core.gain_estimator import GainSettings
from ..core.heave import HeaveCompensator
from ..core.heave import HeaveSettings
from ..core.messages import controller_status
from ..core.node_settings import ControllerSupervision
from ..core.node_settings import NODE_SETTINGS
from ..core.safety import check_depth
from ..core.safety import check_preview
from ..core.safety import contested_reason
from ..core.safety import NO_DEPTH  # one name for the state, as winch/safety has it
from ..core.safety import parse_safety
from ..core.settings import DepthEnvelope
from ..core.settings import WinchLimits
from ..core.stepper import pulse_rate_to_speed
from ..core.stepper import PulseLimiter
from ..core.supervision import Watchdog
from ..core.trajectory import resample_preview

RUNNING = 'running'
STALE_DEPTH = 'depth stale'
NO_SETPOINT = 'no setpoint'
HELD = 'motor held'
CONTESTED = 'inputs contested'
GRAPH_PERIOD = 0.5     # s: how often the graph is asked who publishes what this node obeys
OBEYED = ('depth', 'depth_setpoint_preview', 'winch/safety')


class DmcControllerNode(SettingsNode):
    """The DMC loop, stepped by depth readings."""

    NAME = 'dmc_controller'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        settings = self.settings[dmc.DmcSettings]
        supervision = self.settings[ControllerSupervision]
        self.estimator, self.controller = dmc.build(settings, self.settings[WinchLimits])
        # dmc mode learns the depth per pulse on its own depth readings; None in paper mode.
        self.gain = dmc.gain_estimator_for(settings, self.settings[GainSettings],
                                           self.settings[WinchLimits])
        self.model_gain = dmc.model_gain(settings, self.settings[WinchLimits])
        self.depth_watch = Watchdog(supervision.depth_timeout)
        self.preview_watch = Watchdog(supervision.setpoint_timeout)
        self.preview = None        # (values, spacing)
        # The rate the motor runs at, as the offline simulator has it: our commands through the
        # stepper's limits. (Listening to winch/pulse_rate instead would wake this node 50
        # times a second more for the same number.)
        self.motor = PulseLimiter(self.settings[WinchLimits])
        self.command = 0.0         # Hz, latest commanded
        self.last_step = None      # s
        self.steps = 0
        self.state = None
        self.held_by = None        # what the stepper's safety layer stops the motor for
        self.one_way_hold = False  # the safety layer refuses one direction (not a stop)
        self.contested = None      # reason: an input with more than one publisher
        self.restart = False       # restart the estimator at rest on the next reading
        self.last_graph_check = -math.inf
        self.obeyed = [self.resolve_topic_name(topic) for topic in OBEYED]
        self._warned_short_preview = False
        self.cmd_pub = self.create_publisher(Twist, 'winch/cmd_vel', COMMAND_QOS)
        self.status_pub = self.create_publisher(String, 'controller_status', LATCHED_QOS)
        self.create_subscription(Float64, 'depth', self.on_depth, SENSOR_QOS)
        self.create_subscription(Float64MultiArray, 'depth_setpoint_preview', self.on_preview,
                                 COMMAND_QOS)
        self.create_subscription(String, 'winch/safety', self.on_safety, LATCHED_QOS)
        heave = self.settings[HeaveSettings]
        self.compensator = None     # the heave compensation, dmc mode with an IMU
        self.compensating = False   # whether the last step used it
        self.last_imu = None        # (header stamp s, arrival s) of the last IMU sample
        if settings.mode == dmc.DMC and heave.heave_compensation:
            self.create_subscription(Imu, 'buoy/imu', self.on_imu, SENSOR_QOS)
        # Checks for silence often enough to act within depth_timeout, not every period.
        self.create_timer(supervision.depth_timeout / 3.0, self.watch_inputs)
        self.create_timer(1.0, self.publish_status)
        self._set_state(NO_DEPTH)
        gain = dmc.model_gain(settings, self.settings[WinchLimits])
        self.get_logger().info(
            f'{settings.mode} controller, period {settings.control_period:g} s, horizon '
            f'{settings.prediction_horizon} x {settings.control_period:g} s, '
            f'{settings.control_horizon} moves, model {gain:g} m/pulse')

    def apply_settings(self, changed):
        if dmc.DmcSettings in changed:
            self.estimator.retune(changed[dmc.DmcSettings])
            self.controller.retune(changed[dmc.DmcSettings])
        if GainSettings in changed and self.gain is not None:
            self.gain.retune(changed[GainSettings])
            dmc.follow_gain(self.estimator, self.controller, self.gain)
        if ControllerSupervision in changed:
            self.depth_watch.retune(changed[ControllerSupervision].depth_timeout)
            self.preview_watch.retune(changed[ControllerSupervision].setpoint_timeout)

    def on_preview(self, message):
        try:
            values, spacing = preview_from_message(message)
            self.preview = (check_preview(values, spacing, self.settings[DepthEnvelope]),
                            spacing)
        except ValueError as error:
            self.warnings.warn('preview', f'setpoint preview refused: {error}')
            return
        self.preview_watch.feed(now_seconds(self))

    def on_safety(self, message):
        try:
            state = parse_safety(message.data)
        except ValueError as error:
            self.warnings.warn('safety', f'winch/safety refused: {error!r:.80}')
            return
        stopped, reason = state['stopped'], state['state']
        self.held_by = reason if stopped else None
        self.one_way_hold = not stopped and reason != 'ok'

    def on_imu(self, message):
        now = now_seconds(self)
        stamp = message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec
        heave = self.settings[HeaveSettings]
        settings = self.controller.settings
        # A gap, by the clock here or by the stamps, leaves nothing of the swell's phase.
        fresh = (self.last_imu is not None and now - self.last_imu[1] <= heave.imu_timeout
                 and stamp - self.last_imu[0] <= heave.imu_timeout)
        if fresh and not stamp > self.last_imu[0]:
            self.warnings.warn('imu', f'buoy/imu stamped {stamp:.6f} s, not after the last '
                                      f'({self.last_imu[0]:.6f} s): refused')
            return
        try:
            if not fresh or self.compensator is None:
                # First sample, or back after a gap: the heave model starts again.
                compensator = HeaveCompensator(heave, settings.control_period,
                                               settings.prediction_horizon)
                compensator.step(message.linear_acceleration.z, 0.0)
                self.compensator = compensator
            else:
                self.compensator.step(message.linear_acceleration.z, stamp - self.last_imu[0])
        except ValueError as error:
            self.warnings.warn('imu', f'buoy/imu refused: {error}')
            return
        self.last_imu = (stamp, now)

    def _heave_since(self, now):
        """Return the time since the last IMU sample (s), or None: no compensation now."""
        if self.compensator is None or self.last_imu is None or not self.compensator.ready:
            return None
        since = now - self.last_imu[1]
        return since if 0.0 <= since <= self.settings[HeaveSettings].imu_timeout else None

    def on_depth(self, message):
        now = now_seconds(self)
        try:
            depth = check_depth(message.data)
        except ValueError as error:
            self.warnings.warn('depth', f'depth refused: {error}')
            return
        since = self._heave_since(now)
        if (since is not None) != self.compensating:
            # The loop's measurement changes meaning (cable depth or pressure depth): start
            # again from it rather than take the difference as a displacement.
            self.compensating = since is not None
            self.restart = True
            self.get_logger().info('heave compensation on' if self.compensating else
                                   'heave compensation off: the pressure depth alone')
        if self.compensating:
            depth = self.compensator.cable_depth(depth, since)
        settings = self.controller.settings
        was_stale = self.depth_watch.expired(now)
        self.depth_watch.feed(now)
        if (self.last_step is not None and not was_stale
                and now - self.last_step < 0.75 * settings.control_period):
            return  # a sensor faster than the control rate: decimate
        self.last_step = now
        if self.held_by is not None or self.contested is not None:
            # The motor stands still: so does the model of it, and the estimator restarts
            # from the depth at rest when this ends instead of winding up meanwhile.
            self.motor.stop()
            self.restart = True
            self._command(0.0, CONTESTED if self.contested is not None else HELD)
            return
        applied = self.motor.rate
        if was_stale or self.restart:
            # First reading, back after a gap, or after a hold: start from what is measured,
            # not from a prediction run on without measurements.
            estimate = self.estimator.reset(depth, applied)
            if self.gain is not None:
                self.gain.reset(depth)
            self.restart = False
        else:
            estimate = self.estimator.step(depth, applied, settings.control_period)
            if self.gain is not None:
                # A one-way hold may have stopped the motor without our model of it knowing.
                self.gain.step(depth, applied, settings.control_period,
                               frozen=self.one_way_hold)
                dmc.follow_gain(self.estimator, self.controller, self.gain)
        if self.preview_watch.expired(now):
            self._command(0.0, NO_SETPOINT)
            return
        values, spacing = self.preview
        age = now - self.preview_watch.last
        if age + settings.control_period * settings.prediction_horizon > spacing * (
                len(values) - 1) + 1e-9 and not self._warned_short_preview:
            self.get_logger().warning(
                f'the setpoint preview covers {spacing * (len(values) - 1):g} s, less than the '
                'horizon: raise trajectory_publisher.preview_time (its end is held meanwhile)')
            self._warned_short_preview = True
        reference = resample_preview(values, spacing, age, settings.control_period,
                                     settings.prediction_horizon)
        # The setpoint now, read off the preview at this reading's time: the feed-forward
        # stays exact when readings come late or early (DDS, a loaded machine).
        setpoint_now = float(resample_preview(values, spacing, age - settings.control_period,
                                              settings.control_period, 1)[0])
        if self.compensating:
            reference = self.compensator.reference(reference, since)
            setpoint_now = None  # the compensated reference has no "now" of its own
        self._command(self.controller.step(estimate, reference, setpoint_now), RUNNING)

    def watch_inputs(self):
        now = now_seconds(self)
        if now - self.last_graph_check >= GRAPH_PERIOD:
            self.last_graph_check = now
            self._check_publishers()
        if self.depth_watch.expired(now) and self.state != NO_DEPTH:
            self._command(0.0, STALE_DEPTH, period=self.depth_watch.timeout / 3.0)

    def _check_publishers(self):
        reason = contested_reason({topic: self.publishers_of(topic) for topic in self.obeyed})
        if reason is not None and self.contested is None:
            self.motor.stop()
            self.restart = True
            self.contested = reason
            self._command(0.0, CONTESTED)  # at once, not at the next reading
        elif reason is not None:
            self.warnings.warn('contested', f'{reason}: commanding zero speed until only one is '
                                            'left')
        elif self.contested is not None:
            self.get_logger().info('one publisher of each input again')
        self.contested = reason

    def _command(self, pulse_rate, state, period=None):
        self.command = float(pulse_rate)
        self.motor.step(self.command, self.controller.settings.control_period
                        if period is None else period)
        self.steps += 1
        message = Twist()
        message.linear.z = pulse_rate_to_speed(self.command,
                                               self.settings[WinchLimits].depth_per_pulse)
        self.cmd_pub.publish(message)
        self._set_state(state)

    def _set_state(self, state):
        if state == self.state:
            return
        log = self.get_logger().info if state in (RUNNING, NO_DEPTH) else self.get_logger().warning
        if state == STALE_DEPTH:
            log(f'no depth for {self.depth_watch.timeout:g} s: commanding zero speed')
        elif state == NO_SETPOINT and self.preview is None:
            self.get_logger().info('waiting for a setpoint (no plan yet): holding the winch still')
        elif state == NO_SETPOINT:
            log('no fresh setpoint preview: commanding zero speed')
        elif state == HELD:
            log(f'the stepper holds the motor ({self.held_by}): commanding zero speed until the '
                'hold ends')
        elif state == CONTESTED:
            log(f'{self.contested}: commanding zero speed until only one is left')
        else:
            log(state)
        self.state = state
        self.publish_status()

    def publish_status(self):
        status = controller_status(
            self.state, self.controller.settings.mode, self.steps, self.controller.solves,
            self.command, self.model_gain * self.controller.model_scale,
            self.gain is None or self.gain.frozen, self.compensating,
            None if self.compensator is None else self.compensator.model.heave())
        self.status_pub.publish(String(data=json.dumps(status)))

    def stop_safely(self):
        # The stepper's watchdog would stop the motor anyway; this stops it at once.
        self.cmd_pub.publish(Twist())


def main(args=None):
    """Entry point of ``ros2 run tether_mpc dmc_controller``."""
    return run(DmcControllerNode, args)
