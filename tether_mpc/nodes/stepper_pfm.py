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
``stepper_pfm``: winch speed commands to step pulse frequency, within the motor's limits.

Subscribes ``winch/cmd_vel`` (geometry_msgs/Twist, linear.z m/s, positive up); converts it to a
pulse rate through the drum geometry (or ``depth_per_pulse``), keeps it within
``max_pulse_rate`` and ``max_pulse_accel``, and publishes the applied ``winch/pulse_rate``
(std_msgs/Float64, Hz, positive paying out) and ``winch/cable_out`` (std_msgs/Float64, m). When
commands stop for ``command_timeout`` it ramps the motor down to a stop at ``max_pulse_accel``;
on shutdown it stops at once. With ``port`` set it drives the stepper board over the serial
protocol (``RATE`` on every change, at least every 0.2 s so the board's own watchdog stays
fed; ``STOP`` on every (re)connection and on shutdown); a lost or silent board is retried
with a backoff while the rate is held at zero. Without a port it only publishes (the
simulated plant listens).

The limits, the watchdog and the safety layer are one core block,
:class:`~tether_mpc.core.winch.WinchDriver` (the offline simulator runs the same); this node
feeds it the messages and keeps the ROS parts (graph checks, the board link, logging). The
safety layer (:class:`~tether_mpc.core.safety.SafetyGuard`) has the last word on every rate:
``winch/stop`` (std_msgs/Bool: true stops and latches, false releases) overrides everything;
a stall or slack and a move that overran its plan also latch until released; a second
publisher of ``depth`` or ``winch/cmd_vel`` (looked up in the graph twice a second) holds the
motor until it goes; the cable paid out, counted from the pulses, holds paying out at
``max_cable_out``; no fresh ``depth`` holds the motor until it returns; and the depth envelope
(``surface_margin``, ``max_depth``) refuses motion out of it. ``winch/safety``
(std_msgs/String, JSON, latched) says what holds the motor; ``command_result`` answers each
``winch/stop``. A malformed input is refused with a throttled warning.

With ``state_dir`` set it keeps ``<state_dir>/stepper_pfm.json`` (the cable out, the latched
stops, whether the count is known, whether it stopped cleanly, UTC): written at once on every
latch and release, at most every 0.25 s while the cable out changes, and on a clean stop. At
start it believes it per :class:`~tether_mpc.core.restart.CableOutRestart`: a count it cannot
trust holds paying out (``cable out unknown``) until the payload is seen at the surface.
"""

import json
import math
import time

from geometry_msgs.msg import Twist
from std_msgs.msg import Bool
from std_msgs.msg import Float64
from std_msgs.msg import String

from .boards import poll_board
from .clock import now_seconds
from .process import run
from .qos import COMMAND_QOS
from .qos import LATCHED_QOS
from .qos import SENSOR_QOS
from .settings_node import SettingsNode
from ..core.board_check import parse_state
from ..core.board_check import RateCrossCheck
from ..core.cast_state import parse_cast_state
from ..core.episodes import Episodes
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import SerialSettings
from ..core.node_settings import StateSettings
from ..core.protocol import ProtocolError
from ..core.restart import cable_uncertainty
from ..core.restart import CableOutRestart
from ..core.restart import stepper_state
from ..core.restart import write_due
from ..core.restart import WRITE_PERIOD
from ..core.safety import BOARD
from ..core.safety import BOTTOM
from ..core.safety import CABLE
from ..core.safety import CABLE_IN
from ..core.safety import check_depth
from ..core.safety import contested_reason
from ..core.safety import safety_state
from ..core.safety import SURFACE
from ..core.settings import DepthEnvelope
from ..core.settings import WinchLimits
from ..core.stepper import speed_to_pulse_rate
from ..core.supervision import StepperSettings
from ..core.winch import WinchDriver
from ..io.serial_link import SerialLink
from ..io.state_store import StateFile

WATCH_PERIOD = 0.05    # s: how often the watchdog looks, and the ramp-down step
HEARTBEAT = 0.2        # s: the applied rate is republished at least this often
GRAPH_PERIOD = 0.5     # s: how often the graph is asked who publishes what the motor obeys
OBEYED = ('depth', 'winch/cmd_vel')
# The envelope's edges: holds one way that end by themselves.
EDGES = (SURFACE, BOTTOM, CABLE, CABLE_IN)
EDGE_QUIET = 60.0  # s without a hold at an edge: that run of holds has ended
EDGE_SUMMARY = 3600.0  # s between the lines of a run of holds at an edge that goes on


class StepperPfmNode(SettingsNode):
    """Speed commands to a limited pulse rate, with a command watchdog."""

    NAME = 'stepper_pfm'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        stepper, limits = self.settings[StepperSettings], self.settings[WinchLimits]
        self.driver = WinchDriver.from_settings(self.settings, now_seconds(self))
        # A hold at an edge repeats about 10 times a second while idle there: said when it
        # starts, hourly while it lasts, and when it ends, with a count.
        self.edge_log = Episodes(quiet=EDGE_QUIET, summary=EDGE_SUMMARY)
        self.cable_per_pulse = self.driver.cable_per_pulse
        if abs(self.cable_per_pulse / limits.depth_per_pulse - 1.0) > 0.05:
            self.get_logger().warning(
                f'drum geometry gives {self.cable_per_pulse:.4g} m/pulse but depth_per_pulse is '
                f'{limits.depth_per_pulse:.4g}: the controller model and the limits assume the '
                'latter')
        self.last_publish = -math.inf
        self._restore_state(now_seconds(self))
        serial = self.settings[SerialSettings]
        self.link = (SerialLink(serial.port, serial.baudrate, on_connect=self._on_connect)
                     if serial.port else None)
        if self.driver.cable_out >= self.driver.max_cable_out and self.driver.cable_known:
            self.get_logger().warning(
                f'{"the restored cable out" if self.state_file.enabled else "initial_cable_out"} '
                f'{self.driver.cable_out:g} m is at or past the cable-out limit '
                f'{self.driver.max_cable_out:g} m: paying out is held')
        self.hold = None  # what the safety layer holds the motor for, or None
        self.published_holds = None  # the holds winch/safety last said
        self.last_graph_check = -math.inf
        self.obeyed = [self.resolve_topic_name(topic) for topic in OBEYED]
        self.safety_pub = self.create_publisher(String, 'winch/safety', LATCHED_QOS)
        self.create_subscription(Float64, 'depth', self.on_depth, SENSOR_QOS)
        self.create_subscription(String, 'cast_state', self.on_cast_state, LATCHED_QOS)
        self.create_subscription(Bool, 'winch/stop', self.on_stop, COMMAND_QOS)
        self.rate_pub = self.create_publisher(Float64, 'winch/pulse_rate', SENSOR_QOS)
        self.cable_pub = self.create_publisher(Float64, 'winch/cable_out', SENSOR_QOS)
        self.create_subscription(Twist, 'winch/cmd_vel', self.on_cmd_vel, COMMAND_QOS)
        self.create_timer(WATCH_PERIOD, self.watch)
        self.get_logger().info(
            f'{self.cable_per_pulse:.4g} m/pulse, limits {limits.max_pulse_rate:g} Hz and '
            f'{limits.max_pulse_accel:g} Hz/s, stops after {stepper.command_timeout:g} s '
            'without commands')

    def apply_settings(self, changed):
        self.driver.retune(changed)

    def _restore_state(self, now):
        """Read the state kept in state_dir and believe what the restart rules allow."""
        limits = self.settings[WinchLimits]
        # The longest the count can go unwritten while the motor turns: the write period plus
        # one watch period (writes happen on an update, at least every WATCH_PERIOD).
        self.uncertainty = cable_uncertainty(limits.max_pulse_rate, WRITE_PERIOD + WATCH_PERIOD,
                                             self.cable_per_pulse)
        self.restart = CableOutRestart(self.uncertainty,
                                       self.settings[DepthEnvelope].surface_margin,
                                       self.driver.max_cable_out)
        self.state_file = StateFile(self.settings[StateSettings].state_dir, self.NAME)
        self.last_state_write = -math.inf
        if not self.state_file.enabled:
            return
        state, problem = self.state_file.read()
        decision = self.restart.start(state, problem,
                                      self.settings[StepperSettings].initial_cable_out,
                                      time.time())
        self._believe(decision, restore_latches=True)
        self._keep_state(now)  # from now on, a stop before the next clean one is unclean

    def _believe(self, decision, restore_latches=False):
        """Take a restart decision: the count, whether it is known, latches; log it."""
        self.driver.restore(decision.cable_out, decision.known,
                            decision.latches if restore_latches else ())
        text = f'state: {decision.message}'
        # One call site per severity: rclpy refuses a severity change at one call site.
        if decision.level == 'info':
            self.get_logger().info(text)
        elif decision.level == 'warning':
            self.get_logger().warning(text)
        else:
            self.get_logger().error(text)
        if restore_latches and decision.latches:
            self.get_logger().warning(
                f'still latched from before the restart: {", ".join(decision.latches)} '
                '(release with winch/stop false)')

    def _keep_state(self, now, clean=False):
        """Write the state when it is due (every latch change at once; the count bounded)."""
        if not self.state_file.enabled:
            return
        state = stepper_state(self.driver.cable_out, self.driver.latches,
                              self.driver.cable_known, clean, time.time())
        if not write_due(self.state_file.written, state, now - self.last_state_write):
            return
        error = self.state_file.write(state)
        if error is not None:
            self.warnings.warn('state', f'state not kept: {error} (the winch goes on)')
        else:
            self.last_state_write = now

    def on_depth(self, message):
        try:
            depth = check_depth(message.data)
        except ValueError as error:
            self.warnings.warn('depth', f'depth refused: {error}')
            return
        if not self.driver.cable_known:
            decision = self.restart.depth(depth)
            if decision is not None:
                self._believe(decision)
                self._keep_state(now_seconds(self))
        self.driver.read_depth(depth, now_seconds(self))

    def on_cast_state(self, message):
        try:
            state = parse_cast_state(message.data)
        except ValueError as error:
            self.warnings.warn('cast_state', f'cast_state refused: {error}')
            return
        self.driver.follow_plan(state)

    def on_stop(self, message):
        now = now_seconds(self)
        if message.data:
            self.driver.operator_stop(True)
            self.get_logger().warning('operator stop: motor stopped until released '
                                      '(winch/stop false)')
            self._update(now)
            self.report_command('winch/stop', True, 'motor stopped until released',
                                holding=list(self.driver.holding))
            return
        released = self.driver.operator_stop(False)
        self._update(now, released=released)
        holding = list(self.driver.holding)
        reason = (f'released: {", ".join(released) or "nothing was latched"}; still holding: '
                  f'{", ".join(holding) or "nothing"}')
        self.get_logger().info(f'winch/stop false: {reason}')
        self.report_command('winch/stop', True, reason, released=released, holding=holding)

    def on_cmd_vel(self, message):
        now = now_seconds(self)
        speed = message.linear.z
        fields = (message.linear.x, message.linear.y, speed, message.angular.x,
                  message.angular.y, message.angular.z)
        if not all(math.isfinite(value) for value in fields):
            self.warnings.warn('cmd_vel', f'winch/cmd_vel {fields!r} refused (not all finite): '
                                          'stopping')
            speed = 0.0
        if self.driver.watchdog_stopped:
            self.get_logger().info('winch/cmd_vel is back: following it again')
        self._update(now, speed_to_pulse_rate(speed, self.cable_per_pulse))

    def _update(self, now, commanded_rate=None, released=None):
        """Step the driver to ``now`` with a new command (Hz) or none; report and publish."""
        was_stopped = self.driver.watchdog_stopped
        self.driver.step(commanded_rate, now - self.driver.time)
        if self.driver.watchdog_stopped and not was_stopped:
            age = self.driver.command_age(now)
            self.get_logger().warning(
                f'no winch/cmd_vel for {age:.2f} s: stopping the motor'
                if math.isfinite(age) else 'no winch/cmd_vel yet: stopping the motor')
        self._report_hold(self.driver.hold, released)
        self._publish(now)
        self._keep_state(now)

    def _report_hold(self, hold, released=None):
        holds = (self.driver.holding, self.driver.stopped)
        if holds == self.published_holds and released is None:
            return
        if hold in EDGES or (hold is None and self.hold in EDGES):
            # A controller holding at an edge (the surface, at sea) comes and goes every
            # second: said when it starts and ends, and winch/safety has every change.
            if hold is not None:
                for line in self.edge_log.seen(hold, f'safety: motor held: {hold}',
                                               now_seconds(self)):
                    self.get_logger().warning(line)
        elif hold is None and self.hold is not None:
            self.get_logger().info(f'safety: motor free again (was: {self.hold})')
        elif hold != self.hold:
            self.get_logger().warning(f'safety: motor held: {hold}'
                                      + (' (latched: release with winch/stop false)'
                                         if hold in self.driver.latches else ''))
        self.hold = hold
        self.published_holds = holds
        state = safety_state(hold, hold in self.driver.latches, self.driver.holding,
                             self.driver.stopped, released)
        self.safety_pub.publish(String(data=json.dumps(state)))

    def _check_publishers(self, now):
        reason = contested_reason({topic: self.publishers_of(topic) for topic in self.obeyed})
        if reason is not None:
            self.warnings.warn('contested', f'{reason}: motor held until only one is left')
        elif self.driver.contested is not None:
            self.get_logger().info('one publisher of each input again')
        if reason != self.driver.contested:
            self.driver.contest(reason)
            self._update(now)

    def _on_connect(self, link):
        # Whatever the motor was doing before the link broke, it starts again from a stop.
        link.send('STOP')
        self.driver.halt()
        # A fresh board: its reports are checked against what is sent from now on.
        self.board_rate = RateCrossCheck()
        self.board_rate.commanded(now_seconds(self), 0.0)
        self.get_logger().info(f'stepper board connected on {link.url}: motor stopped')

    def _serve_board(self):
        now = now_seconds(self)
        if self.link.connected:
            self.board_rate.commanded(now, self.driver.rate)  # the rate last sent
        for message in poll_board(self, self.link, 'stepper board'):
            if message.verb == 'STATE':
                self._check_board_state(now, message)
            elif message.verb == 'ERR':
                self.warnings.warn('err', f'stepper board refused a line: '
                                          f'{",".join(message.fields)[:80]}')
            else:
                self.warnings.warn('board', f'stepper board: unexpected {message.verb[:12]}')
        if not self.link.connected:
            self.driver.halt()  # no board: nothing moves, and nothing is claimed to

    def _check_board_state(self, now, message):
        """Check one STATE: well formed, and the rate it reports the one commanded."""
        try:
            rate, _, flag = parse_state(message)
        except ProtocolError as error:
            self.warnings.warn('board', f'stepper board: {error}')
            return
        if flag == 'WDOG':
            self.warnings.warn('wdog', 'stepper board stopped the motor itself (its '
                                       'watchdog): commands were not reaching it')
        fault = self.board_rate.reported(now, rate)
        if fault is not None:
            self.link.send('STOP')
            self.driver.latch(BOARD)  # held at 0 until winch/stop false releases it
            self._update(now)
            self.warnings.warn('board rate', f'stepper board: {fault}: motor stopped and '
                                             'latched (release with winch/stop false)')

    def _publish(self, now):
        if self.link is not None and not self.link.send('RATE', float(self.driver.rate)):
            self.driver.halt()
        self.rate_pub.publish(Float64(data=self.driver.rate))
        self.cable_pub.publish(Float64(data=self.driver.cable_out))
        self.last_publish = now

    def watch(self):
        now = now_seconds(self)
        for line in self.edge_log.tick(now):
            self.get_logger().info(line)
        if self.link is not None:
            self._serve_board()
        if now - self.last_graph_check >= GRAPH_PERIOD:
            self.last_graph_check = now
            self._check_publishers(now)
        if self.driver.command_expired(now) or now - self.last_publish >= HEARTBEAT:
            # Commands stopped: the driver ramps the motor down. Slow commands: keep ramping
            # toward the last one, and show the motor is alive.
            self._update(now)

    def stop_safely(self):
        now = now_seconds(self)
        self.driver.stop(now - self.driver.time)
        self._publish(now)
        if self.link is not None:
            self.link.send('STOP')
            self.link.close()
        self.get_logger().info('motor stopped')
        self._keep_state(now, clean=True)


def main(args=None):
    """Entry point of ``ros2 run tether_mpc stepper_pfm``."""
    return run(StepperPfmNode, args)
