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

Every command is answered on ``command_result`` (see ``SettingsNode.report_command``): taken,
refused with the reason, or superseded (commands that come faster than ``publish_period`` are
coalesced to the newest, and the others are answered and counted, never dropped unsaid). While
``winch/safety`` says a latched hold is in force the plan is ``paused``: the setpoint stays
where the payload is; on release the rest of the plan runs again from the measured depth, with
a fresh lead-in, as a new plan.

It hears ``depth`` while idle or paused and in every hold (from 1 s before it): each hold with
``hold_time`` > 0 is reported when it ends on ``hold_event`` (std_msgs/String, JSON, see
``core/holds.py``: its times, the depth's count, mean, spread and range), and a hold "until
settled" that settles ends early (a "settled" event first): the rest of the plan is re-timed
from then, the same plan number, a new preview at once.
"""

import hashlib
import math
import time

from std_msgs.msg import Float64
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String

from .clock import now_seconds
from .preview import preview_message
from .process import run
from .qos import COMMAND_QOS
from .qos import COMMAND_QUEUE_QOS
from .qos import LATCHED_QOS
from .qos import RESULT_QOS
from .qos import SENSOR_QOS
from .settings_node import SettingsNode
from .settings_node import StartupError
from ..core.cast_state import cast_state
from ..core.cast_state import cast_state_text
from ..core.cast_state import RESUMED
from ..core.holds import hears_depth
from ..core.holds import hold_event_text
from ..core.holds import HoldMonitor
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import StateSettings
from ..core.restart import plan_to_resume
from ..core.restart import planner_state
from ..core.restart import recovery_plan
from ..core.restart import recovery_source
from ..core.restart import RestartSettings
from ..core.safety import parse_safety
from ..core.settings import DepthEnvelope
from ..core.settings import WinchLimits
from ..core.supervision import PublisherSettings
from ..core.trajectory import CastPlanError
from ..core.trajectory import move_plan
from ..core.trajectory import plan_from
from ..core.trajectory import Trajectory
from ..core.trajectory import TrajectorySettings
from ..io.params import load_cast
from ..io.params import parse_cast
from ..io.state_store import StateFile

# What a hostile plan can raise besides CastPlanError: still a refusal, never a crash.
PLAN_ERRORS = (ValueError, ArithmeticError, LookupError, TypeError, RecursionError)


def plan_digest(text):
    """Return the short hash of a cast plan's text by which its sender knows its answer."""
    return hashlib.sha256(text.encode('utf-8', 'surrogatepass')).hexdigest()[:12]


class TrajectoryPublisherNode(SettingsNode):
    """Cast plans and depth commands to a setpoint stream."""

    NAME = 'trajectory_publisher'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        publisher = self.settings[PublisherSettings]
        self.trajectory = None
        self.plan_number = 0
        self.plan_source = ''
        self.measured_depth = None
        self._state = None
        self._pending = None  # [plan, source, start time or None]: cast_file waiting to start
        self._command = None  # the newest command not acted on yet: (topic, plan, target, fields)
        self._superseded = 0  # commands answered as superseded before they were acted on
        self.safety_latched = False
        # While a latched hold is in force: {'depth': m held, 'plan': (plan, source, target,
        # is the interrupted rest) run on release, 'measured': depth heard, 'since': s}.
        self._paused = None
        self._last_preview = -math.inf
        self._read_plan_state()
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
        self.holds = HoldMonitor()  # the holds of the running plan: depth heard, settled
        self.hold_event_pub = self.create_publisher(String, 'hold_event', RESULT_QOS)
        self._depth_subscription = None
        self._listen_to_depth(True)
        self.create_subscription(Float64, 'depth_command', self.on_depth_command,
                                 COMMAND_QUEUE_QOS)
        self.create_subscription(String, 'cast_plan', self.on_cast_plan, COMMAND_QUEUE_QOS)
        self.create_subscription(String, 'winch/safety', self.on_safety, LATCHED_QOS)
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
        """Hear the depth while idle or paused, and in holds; a move is its own starting point."""
        if listen and self._depth_subscription is None:
            self.measured_depth = None
            self._depth_subscription = self.create_subscription(Float64, 'depth', self.on_depth,
                                                                SENSOR_QOS)
        elif not listen and self._depth_subscription is not None:
            self.destroy_subscription(self._depth_subscription)
            self._depth_subscription = None

    def on_depth(self, message):
        depth, top = message.data, self.settings[DepthEnvelope].max_depth
        if not (math.isfinite(depth) and -top <= depth <= 2.0 * top):
            self.warnings.warn('depth', f'depth {depth!r} m refused: not a number, or far '
                               f'outside the depth range 0 .. {top:g} m')
            return
        self.measured_depth = depth
        self._hold_sample(depth)
        if self._paused is not None and not self._paused['measured']:
            # Hold where the payload is, now that it is known (the motor is held anyway).
            self._paused.update(depth=self._clamp(depth), measured=True)
            self._last_preview = -math.inf

    def _clamp(self, depth):
        return min(max(depth, 0.0), self.settings[DepthEnvelope].max_depth)

    def _current(self, now):
        """Return ``(depth, speed)`` a new plan starts from, or None if nothing is known."""
        if self.trajectory is not None:
            return self.trajectory.setpoint(now), self.trajectory.depth_rate(now)
        if self.measured_depth is None:
            return None
        return self._clamp(self.measured_depth), 0.0

    def begin(self, plan, source, command=None, now=None, start=None):
        """
        Start ``plan`` (or a move to depth ``command``) now; return an error text or None.

        It starts from ``start`` (depth m, speed m/s) if given, else from the setpoint (or, with
        no plan yet, the measured depth).
        """
        now = now_seconds(self) if now is None else now
        current = self._current(now) if start is None else start
        if current is None:
            return 'no depth reading yet, so there is nowhere to start from'
        depth, speed = current
        try:
            if command is not None:
                plan = move_plan(depth, command, start_speed=speed)
            else:
                led_in = plan_from(plan, depth, speed)
                if led_in is not plan:
                    self._trajectory_for(plan)  # errors name the sender's segments, not ours
                plan = led_in
            trajectory = self._trajectory_for(plan, now)
        except PLAN_ERRORS as error:
            return str(error)[:300]
        self._end_hold_under_way(now)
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
        fields = {'value': target if math.isfinite(target) else str(target)}
        if not (math.isfinite(target) and 0.0 <= target <= top):
            why = f'outside 0 .. {top:g} m' if math.isfinite(target) else 'not a number'
            self._refuse(f'depth_command {why}', 'depth_command',
                         f'depth_command {target!r} m refused: {why}; nothing changed', fields)
            return
        self._take_command('depth_command', None, target, fields)

    def on_cast_plan(self, message):
        fields = {'plan_hash': plan_digest(message.data)}
        try:
            plan = parse_cast(message.data)
        except PLAN_ERRORS as error:
            self._refuse('cast_plan text', 'cast_plan',
                         f'cast_plan refused: {str(error)[:300]}; nothing changed', fields)
            return
        try:
            self._trajectory_for(plan)  # refused now, so that it supersedes nothing
        except PLAN_ERRORS as error:
            self._refuse('cast_plan plan', 'cast_plan',
                         f'cast_plan refused: {str(error)[:300]}; nothing changed', fields)
            return
        self._take_command('cast_plan', plan, None, fields)

    def _refuse(self, kind, topic, text, fields):
        self.warnings.warn(kind, text)
        self.report_command(topic, False, text, **fields)

    def _take_command(self, topic, plan, target, fields):
        """Keep the newest command for the next tick; answer the one it supersedes."""
        if self._command is not None:
            self._superseded += 1
            old_topic, _, _, old_fields = self._command
            self.report_command(old_topic, False, 'superseded by a newer command before it was '
                                'acted on', superseded=self._superseded, **old_fields)
            self.warnings.warn('superseded', f'{self._superseded} command(s) so far superseded '
                               'by a newer one before they were acted on (commands come faster '
                               'than publish_period): only the newest runs')
        self._command = (topic, plan, target, fields)

    def _act_on_command(self, now):
        topic, plan, target, fields = self._command
        self._command = None
        source = f'depth_command {target:g} m' if topic == 'depth_command' else 'cast_plan'
        if self._paused is not None:
            self._paused['plan'] = (plan, source, target, False)
            self.get_logger().warning(f'{source} taken: a latched safety hold is in force, so '
                                      'it starts when the hold is released')
            self.report_command(topic, True, 'a latched safety hold is in force: it starts when '
                                'the hold is released', deferred=True, **fields)
            return
        error = self.begin(plan, source, command=target, now=now)
        if error:
            self._refuse(f'{topic} start', topic, f'{source} refused: {error}; nothing changed',
                         fields)
        else:
            self.report_command(topic, True, plan=self.plan_number, **fields)

    def on_safety(self, message):
        try:
            safety = parse_safety(message.data)
        except ValueError as error:
            self.warnings.warn('safety', f'winch/safety refused ({error}): {message.data[:80]!r}')
            return
        latched = safety['latched']
        if latched and not self.safety_latched:
            self.safety_latched = True
            self._pause(now_seconds(self), safety['state'])
        elif not latched and self.safety_latched:
            self.safety_latched = False
            self._resume(now_seconds(self))

    def _pause(self, now, hold):
        """Stop the plan's clock: hold the setpoint, keep what is left of the plan."""
        remaining = None
        depth = None
        if self.trajectory is not None:
            source = self.plan_source
            source += '' if source.endswith(RESUMED) else RESUMED
            remaining = (self.trajectory.remaining_plan(now), source, None, True)
            depth = self._clamp(self.trajectory.setpoint(now))  # until the payload is heard
            self._end_hold_under_way(now)
        self._paused = {'depth': depth, 'plan': remaining, 'measured': False, 'since': now}
        self._listen_to_depth(True)
        self.get_logger().warning(f'safety hold latched ({hold}): the plan is paused until it is '
                                  'released')
        self._last_preview = -math.inf
        self._publish_state(now)

    def _resume(self, now):
        paused, self._paused = self._paused, None
        if paused is None or paused['plan'] is None:
            self.get_logger().info('safety hold released: no plan to continue')
            self._publish_state(now)
            return
        plan, source, target, remaining = paused['plan']
        known = self.measured_depth if self.measured_depth is not None else paused['depth']
        start = None if known is None else (self._clamp(known), 0.0)
        if remaining:  # then there was a plan, so a depth to hold: start is known
            plan = dict(plan, start_depth=start[0], start_speed=0.0)  # its first move: a lead-in
        error = self.begin(plan, source, command=target, now=now, start=start)
        if error:
            # Never run on the old plan's clock: no setpoint is safer (the controller holds).
            self.get_logger().error(f'safety hold released, but the plan cannot continue: '
                                    f'{error}; no setpoint until a new command')
            self.trajectory = None
            self._listen_to_depth(True)
        else:
            self.get_logger().info('safety hold released: continuing from '
                                   f'{self.trajectory.setpoint(now):.3f} m')
        self._publish_state(now)

    def tick(self):
        now = now_seconds(self)
        if self._command is not None:
            self._act_on_command(now)
        self._schedule_pending(now)
        self._start_recovery(now)
        if (self._pending is not None and self._pending[2] is not None and now >= self._pending[2]
                and self._paused is None):
            plan, source, _ = self._pending
            error = self.begin(plan, source, now=now)
            if error is None:
                self._pending = None
            else:
                self.get_logger().warning(f'cast {source} not started yet: {error}',
                                          throttle_duration_sec=2.0)
        held = self._paused['depth'] if self._paused is not None else None
        if self.trajectory is None or (self._paused is not None and held is None):
            return
        if held is None:
            self._follow_holds(now)
        publisher = self.settings[PublisherSettings]
        self.setpoint_pub.publish(Float64(data=self.trajectory.setpoint(now)
                                          if held is None else held))
        if now - self._last_preview >= publisher.preview_period * 0.999:
            self.publish_preview(now)
        self._publish_state(now)

    def publish_preview(self, now):
        publisher = self.settings[PublisherSettings]
        period = publisher.publish_period
        count = int(math.ceil(publisher.preview_time / period))
        if self._paused is not None:
            values = [self._paused['depth']] * (count + 1)
        else:
            values = self.trajectory.preview(now - period, period, count + 1)  # now, now + ..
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
        held = self._paused['depth'] if self._paused is not None else None
        # While paused, the segment is the one the pause interrupted, not where the clock is.
        state = cast_state(now if held is None else self._paused['since'], self.trajectory,
                           self.plan_number, self.plan_source, paused_depth=held)
        state['time'] = now
        key = (state['state'], state['segment'], state['plan'], state.get('target_depth'),
               state.get('plan_end'), state.get('settled'))
        if key == self._state:
            return
        self._state = key
        self._keep_plan_state(state)
        self.state_pub.publish(String(data=cast_state_text(state)))
        self.get_logger().info(f'cast state: {state["state"]} segment {state["segment"]}/'
                               f'{state["segments"]} (plan {state["plan"]})')

    # The holds part: the depth heard in every hold, holds "until settled", hold_event.

    def _follow_holds(self, now):
        """Report the holds that ended; hear the depth in holds (and just before) only."""
        for record in self.holds.follow(self.trajectory, self.plan_number, self.plan_source,
                                        now):
            self._publish_hold_event(record, now)
        self._listen_to_depth(hears_depth(self.trajectory, now))

    def _end_hold_under_way(self, now):
        """Report the hold a new plan or a pause cuts short as interrupted."""
        if self.trajectory is None or self._paused is not None:
            return
        for record in self.holds.finish(self.trajectory, self.plan_number, self.plan_source,
                                        now):
            self._publish_hold_event(record, now)

    def _hold_sample(self, depth):
        """Count a depth in the hold under way; end a hold "until settled" once it settles."""
        if self.trajectory is None or self._paused is not None:
            return
        now = now_seconds(self)
        record = self.holds.sample(now, depth)
        if record is None:
            return
        self._publish_hold_event(record, now)
        # Ended at the next tick, so that cast_state says so (holding, settled, the new times).
        end = now + self.settings[PublisherSettings].publish_period
        try:
            self.trajectory = self.trajectory.end_hold(end)
        except ValueError:
            return  # its hold time runs out before the next tick anyway
        self._last_preview = -math.inf  # the controller needs the re-timed plan now
        self.get_logger().info(
            f'plan {self.plan_number} segment {record["segment"]}: settled at '
            f'{record["target_depth"]:.3f} m; the rest of the plan goes on from now (ends in '
            f'{self.trajectory.end_time - now:.1f} s)')
        self._publish_state(now)

    def _publish_hold_event(self, record, now):
        try:
            text = hold_event_text(record, now, time.time() - time.monotonic())
        except ValueError as error:  # never expected: the monitor builds them
            self.get_logger().error(f'hold event not sent: {error}')
            return
        self.hold_event_pub.publish(String(data=text))

    # The restart part: the state kept in state_dir, and the recovery after an unclean stop.

    def _read_plan_state(self):
        """Read what state_dir kept: a plan cut short by an unclean stop is recovered."""
        self._state_file = StateFile(self.settings[StateSettings].state_dir, self.NAME)
        self._recovery = None  # (source, plan) cut short, until its recovery starts
        self._last_cast = None  # the cast state last kept
        state, problem = self._state_file.read()
        if problem is not None:
            self.get_logger().error(f'state: {problem}; if a plan was running when the stack '
                                    'stopped, it is not known: no recovery plan')
            return
        if state is None:
            return
        try:
            self._recovery = plan_to_resume(state)
        except ValueError as error:
            self.get_logger().error(f'state: stored state refused ({error}): no recovery plan')
            return
        self.plan_number = state['plan']  # plan numbers go on from before the restart
        if self._recovery is None:
            self.get_logger().info(f'state: the stack stopped cleanly (last plan {state["plan"]})')
            return
        source, plan = self._recovery
        action = self.settings[RestartSettings].restart_action
        self.get_logger().error(
            f'state: the stack stopped uncleanly during plan {plan} ({source}); once a depth is '
            f'heard, restart recovery: {action}')

    def _keep_plan_state(self, cast, clean=False):
        """Write whether a plan runs (a recovery still to start counts as running)."""
        self._last_cast = cast
        error = self._state_file.write(planner_state(cast, clean, time.time(), self._recovery))
        if error is not None:
            self.warnings.warn('state', f'state not kept: {error} (the plan goes on)')

    def _start_recovery(self, now):
        """Start the recovery plan once a depth is heard, unless a command came first."""
        if self._recovery is None or self._paused is not None:
            return
        source, plan = self._recovery
        if self.trajectory is not None:
            self._recovery = None
            self.get_logger().warning(f'a command came before the restart recovery after plan '
                                      f'{plan} started: no recovery plan')
            return
        if self.measured_depth is None:
            return
        settings, limits = self.settings[RestartSettings], self.settings[WinchLimits]
        fraction = self.settings[TrajectorySettings].speed_fraction
        depth = self._clamp(self.measured_depth)
        recovery = recovery_plan(settings, depth, fraction * limits.max_speed,
                                 fraction * limits.max_accel)
        self._recovery = None  # kept as running no more: the recovery plan itself is
        error = self.begin(recovery, recovery_source(settings.restart_action, source, plan),
                           now=now, start=(depth, 0.0))
        if error is not None:
            self.get_logger().error(f'restart recovery cannot start: {error}; no setpoint '
                                    'until a command')

    def stop_safely(self):
        if self._last_cast is not None:
            self._keep_plan_state(self._last_cast, clean=True)


def main(args=None):
    """Entry point of ``ros2 run tether_mpc trajectory_publisher``."""
    return run(TrajectoryPublisherNode, args)
