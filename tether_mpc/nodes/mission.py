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
``mission``: runs a mission, unattended: each cast plan at its time, once, on the stack.

Takes a mission from ``mission_file`` at start or on the ``mission`` topic (std_msgs/String:
the mission YAML with its casts inline; answered on ``command_result``: taken with its first
slot's time, or refused with the line named). A mission sent while one of its casts runs is
refused (send it between casts, or ``mission_stop`` first); the same mission sent again keeps
its progress. ``mission_stop`` (std_msgs/Empty) ends it after the current cast.

Sends each cast as ``cast_plan`` (the plan's text) when its slot's time comes and the winch is
ready (``cast_state`` waiting or done, ``winch/safety`` not latched, the planner listening),
follows it through the planner's answer and ``cast_state`` to ``done`` (a plan resumed after a
safety hold is the same cast), and records each slot: done, failed, missed, skipped or
interrupted, with the reason. Publishes ``mission_state`` (std_msgs/String, JSON, latched) on
every change. With ``data_dir`` set, writes every ``hold_event`` of kind ``hold`` to the day's
hold files. Its progress and the mission are kept in ``<state_dir>/mission.json`` (atomically),
so that after any stop it resumes: the cast that was running is recorded ``interrupted`` and
never run again, and the mission goes on at its next slot once the winch is ready.

The schedule runs on trusted time (``clock_source``, :mod:`tether_mpc.core.clock_trust`): with
``system``, the wall clock is believed once the system says it is synchronised, and before that
the mission plans from steady time since the last trusted time kept in its state file (a lower
bound after a reboot; with none kept, no cast starts until the clock is synchronised). A step
of the wall clock larger than ``max_clock_jump`` is logged with both times and kept in the
progress; a clock that goes back moves the schedule back without running a slot twice.
"""

import json
import math
import time

from std_msgs.msg import Empty
from std_msgs.msg import Float64
from std_msgs.msg import String

from .clock import now_seconds
from .process import run
from .qos import COMMAND_QOS
from .qos import COMMAND_QUEUE_QOS
from .qos import LATCHED_QOS
from .qos import RESULT_QOS
from .settings_node import SettingsNode
from .settings_node import StartupError
from .trajectory_publisher import plan_digest
from ..core.cast_state import parse_cast_state
from ..core.clock_trust import ClockSettings
from ..core.clock_trust import SYSTEM
from ..core.clock_trust import TrustedTime
from ..core.clock_trust import utc_label
from ..core.holds import dated_by_start
from ..core.holds import parse_hold_event
from ..core.json_text import json_object
from ..core.mission import Inputs
from ..core.mission import mission_state
from ..core.mission import MissionError
from ..core.mission import MissionRunner
from ..core.mission import MissionSettings
from ..core.mission import parse_mission
from ..core.mission import PLANNER
from ..core.mission import RUNNING
from ..core.mission import SENSOR
from ..core.mission import STOPPING
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import StateSettings
from ..core.safety import parse_safety
from ..io.daily import append_hold
from ..io.daily import NetcdfNotUpdated
from ..io.missions import load_mission
from ..io.missions import MAX_MISSION_CHARS
from ..io.missions import parse_mission_text
from ..io.state_store import StateFile
from ..io.system_clock import boot_id
from ..io.system_clock import clock_synchronised

# Longest command_result text read (real ones: < 1000).
MAX_TEXT = 4096
# How often the graph is asked whether the planner listens on cast_plan, s.
GRAPH_PERIOD = 0.5
# How often the system is asked whether its clock is synchronised (clock_source system), s.
SYNC_PERIOD = 5.0
# How often the trusted time is kept in the state file, s (steady time).
ANCHOR_PERIOD = 600.0


class MissionNode(SettingsNode):
    """A mission's schedule on the running stack, kept across restarts."""

    NAME = 'mission'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        settings = self.settings[MissionSettings]
        self.store = StateFile(self.settings[StateSettings].state_dir, self.NAME)
        self.runner = None
        self.kept = {}  # what the state file holds besides the progress (origin, file digest)
        self.cast_state = None
        self.cast_states = []
        self.safety = None
        self.answers = []
        self._listening = (False, -math.inf)  # (planner listens on cast_plan, when asked)
        self.boot = boot_id()
        self.clock = None  # the trusted time, made in _start from what was kept
        self._synced = (False, -math.inf)  # (the system said synchronised, when asked)
        self._anchor_kept = -math.inf
        self._start(settings.mission_file)
        self.plan_pub = self.create_publisher(String, 'cast_plan', COMMAND_QOS)
        self.depth_pub = self.create_publisher(Float64, 'depth_command', COMMAND_QOS)
        self.tare_pub = self.create_publisher(Empty, 'tare', COMMAND_QOS)
        self.state_pub = self.create_publisher(String, 'mission_state', LATCHED_QOS)
        self.create_subscription(String, 'mission', self.on_mission, COMMAND_QUEUE_QOS)
        self.create_subscription(Empty, 'mission_stop', self.on_stop, COMMAND_QUEUE_QOS)
        self.create_subscription(String, 'cast_state', self.on_cast_state, LATCHED_QOS)
        self.create_subscription(String, 'winch/safety', self.on_safety, LATCHED_QOS)
        self.create_subscription(String, 'command_result', self.on_result, RESULT_QOS)
        self.create_subscription(String, 'hold_event', self.on_hold_event, RESULT_QOS)
        self.create_timer(settings.check_period, self.tick)
        self._publish_state()

    # Start: the kept state, the mission file.
    def _start(self, mission_file):
        kept, problem = self.store.read()
        if problem:
            self.get_logger().warning(f'{problem}: starting without the kept mission')
        kept = kept or {}
        clock = self.settings[ClockSettings]
        self.clock = TrustedTime(clock.clock_source, clock.max_clock_jump, kept.get('clock'),
                                 self.boot)
        now = self.utc()
        self.get_logger().info(
            f'clock_source {clock.clock_source}: '
            + (f'{utc_label(now)} from {self.clock.basis}' if now is not None else
               'no trusted time yet: no cast starts until the clock is synchronised'))
        jump = clock.max_clock_jump
        resumed = None
        if kept.get('mission') is not None:
            try:
                mission = parse_mission(kept['mission'], self.settings)
                resumed = MissionRunner(mission, now, kept.get('progress'), jump)
            except MissionError as error:
                self.get_logger().warning(f'the kept mission cannot be resumed ({error}): '
                                          'dropped')
        self.kept = {'origin': kept.get('origin', ''), 'file_digest': kept.get('file_digest')}
        if mission_file:
            try:
                from_file = load_mission(mission_file, self.settings)
            except MissionError as error:
                raise StartupError(f'{self.NAME}: mission_file: {error}') from None
            if resumed is None or kept.get('file_digest') != from_file.digest:
                # A new or changed file is a new order; an unchanged one resumes what ran.
                if resumed is not None:
                    self.get_logger().warning(
                        f'mission_file {mission_file} has changed since the kept mission '
                        f'{resumed.mission.name} started: running the mission of the file')
                self.kept = {'origin': f'file {mission_file}', 'file_digest': from_file.digest}
                resumed = MissionRunner(from_file, now, max_jump=jump)
                if resumed.nothing_to_run() is not None:
                    # Not a refused start: under systemd that would never be retried, and
                    # the winch runs on without a mission anyway.
                    self.get_logger().error(f'mission_file {mission_file}: '
                                            f'{resumed.nothing_to_run()}')
        self.runner = resumed
        if self.runner is not None:
            state = self.runner.state
            self.get_logger().info(
                f'mission {self.runner.mission.name} ({self.kept["origin"] or "kept"}): '
                f'{state["state"]}, next slot {state["next"]}, counts {state["counts"]}')
        else:
            self.get_logger().info('no mission: waiting for one on the mission topic')

    # What the stack says.
    def on_cast_state(self, message):
        try:
            state = parse_cast_state(message.data)
        except ValueError as error:
            self.warnings.warn('cast_state', f'cast_state refused: {error}')
            return
        self.cast_state = state
        self.cast_states.append(state)
        del self.cast_states[:-100]

    def on_safety(self, message):
        try:
            safety = parse_safety(message.data)
        except ValueError as error:
            self.warnings.warn('safety', f'winch/safety refused ({error}): '
                               f'{message.data[:80]!r}')
            return
        self.safety = {'latched': safety['latched'], 'state': safety['state']}

    def on_result(self, message):
        try:
            answer = json_object(message.data, 'command_result', MAX_TEXT)
            if not isinstance(answer.get('node'), str) or not isinstance(
                    answer.get('command'), str) or not isinstance(answer.get('accepted'), bool):
                raise ValueError('node, command text and accepted true or false expected')
        except ValueError as error:
            self.warnings.warn('command_result', f'command_result refused ({error}): '
                               f'{message.data[:80]!r}')
            return
        if answer['node'] in (PLANNER, SENSOR):
            self.answers.append(answer)
            del self.answers[:-200]

    def on_hold_event(self, message):
        try:
            event = parse_hold_event(message.data)
        except ValueError as error:
            self.warnings.warn('hold_event', f'hold_event refused: {error}')
            return
        if event.get('event') != 'hold':
            return
        if self.runner is not None:
            self.runner.note_hold()
        data_dir = self.settings[MissionSettings].data_dir
        if not data_dir:
            return
        if self.utc() is not None:
            # The planner dated it by the wall clock when it published; the rows go by the
            # trusted time of the hold's start (across a step since: the time of then, the
            # day of its bag).
            event = dated_by_start(event, time.time() - now_seconds(self), self.clock.utc_at)
        try:
            path = append_hold(
                data_dir, event, station=self.get_namespace().strip('/').split('/')[-1] or 'buoy')
        except NetcdfNotUpdated as error:
            # The row is kept: only the NetCDF lags, until the day's next hold rewrites it.
            self.warnings.warn('daily', f'hold of plan {event.get("plan")} segment '
                               f'{event.get("segment")} written to {error.csv}, but the '
                               f'NetCDF beside it NOT updated ({error.error}): it is rewritten '
                               'whole, this hold with it, at the next hold')
            return
        except (OSError, ValueError) as error:
            # The winch goes on: the data is lost, and said so.
            self.warnings.warn('daily', f'hold of plan {event.get("plan")} segment '
                               f'{event.get("segment")} NOT written to {data_dir}: {error}')
            return
        self.get_logger().info(f'hold at {event.get("target_depth")} m (plan '
                               f'{event.get("plan")} segment {event.get("segment")}) written '
                               f'to {path}')

    # Commands.
    def on_mission(self, message):
        fields = {'mission_hash': plan_digest(message.data)}
        try:
            if len(message.data) > MAX_MISSION_CHARS:
                raise MissionError((), f'longer than {MAX_MISSION_CHARS} characters')
            mission = parse_mission_text(message.data, self.settings)
        except MissionError as error:
            self._refuse('mission', f'mission refused: {str(error)[:300]}', fields)
            return
        now = self.utc()
        if now is None:
            self._refuse('mission', 'mission refused: no trusted time yet (clock_source system: '
                         'the clock is not synchronised and no trusted time was kept)', fields)
            return
        runner = self.runner
        if runner is not None and not runner.finished and runner.mission.digest == \
                mission.digest:
            self.report_command('mission', True, 'this mission already runs: its progress is '
                                'kept', name=mission.name, **self._next(runner), **fields)
            return
        if runner is not None and runner.state['state'] in (RUNNING, STOPPING):
            self._refuse('mission', f'mission {mission.name} refused: a cast of mission '
                         f'{runner.mission.name} runs (slot {runner.state["running"]["slot"]}); '
                         'send it between casts, or mission_stop first', fields)
            return
        fresh = MissionRunner(mission, now, max_jump=self.settings[ClockSettings].max_clock_jump)
        if fresh.nothing_to_run() is not None:
            self._refuse('mission', f'mission refused: {fresh.nothing_to_run()}', fields)
            return
        if runner is not None and not runner.finished:
            self.get_logger().warning(f'mission {runner.mission.name} replaced by '
                                      f'{mission.name} (between casts)')
        self.runner = fresh
        self.kept['origin'] = 'mission topic'
        self.get_logger().info(f'mission {mission.name} taken: {mission.slots or "unbounded"} '
                               f'slot(s), first {self._next(self.runner)["next_time"]}')
        self._keep()
        self.report_command('mission', True, name=mission.name, **self._next(self.runner),
                            **fields)

    def _next(self, runner):
        described = runner.describe(self.utc_or_wall())
        return {'next_slot': described['next_slot'], 'next_time': described['next_time'],
                'slots': described['slots']}

    def on_stop(self, message):
        if self.runner is None:
            self._refuse('mission_stop', 'mission_stop refused: no mission was given', {})
            return
        what = self.runner.stop()
        self.get_logger().info(f'mission_stop: mission {self.runner.mission.name} {what}')
        self._keep()
        self.report_command('mission_stop', True, what, name=self.runner.mission.name,
                            state=self.runner.state['state'])

    def _refuse(self, command, text, fields):
        self.warnings.warn(command, text)
        self.report_command(command, False, text, **fields)

    # The schedule.
    def _planner_listening(self, now):
        listening, asked = self._listening
        if now - asked >= GRAPH_PERIOD:
            topic = self.resolve_topic_name('cast_plan')
            listening = any(info.node_name == PLANNER
                            and info.node_namespace == self.get_namespace()
                            for info in self.get_subscriptions_info_by_topic(topic))
            self._listening = (listening, now)
        return listening

    # Trusted time.
    def utc(self):
        """Return the UTC time to act on (s), or None; log and keep each clock event."""
        steady = now_seconds(self)
        synced, asked = self._synced
        if self.clock.source == SYSTEM and not synced and steady - asked >= SYNC_PERIOD:
            synced = clock_synchronised()
            self._synced = (synced, steady)
        for event in self.clock.update(time.time(), steady, synced):
            if event['log'] == 'warning':  # rclpy: one severity per call site
                self.get_logger().warning(event['text'])
            else:
                self.get_logger().info(event['text'])
            if self.runner is not None:
                self.runner.note_clock(event)
        return self.clock.now

    def utc_or_wall(self):
        """Return the trusted time, or the wall clock when there is none (for the labels)."""
        return self.clock.now if self.clock.now is not None else time.time()

    def tick(self):
        runner = self.runner
        if runner is None:
            return
        steady = now_seconds(self)
        now = self.utc()
        if now is None:
            return  # no time to act on: said at start, and in mission_state
        inputs = Inputs(steady=steady, cast_state=self.cast_state, cast_states=self.cast_states,
                        safety=self.safety, answers=self.answers,
                        planner_listening=runner.finished or self._planner_listening(steady),
                        trusted=self.clock.trusted, boot=self.boot)
        self.cast_states, self.answers = [], []
        for action in runner.step(now, inputs):
            self._act(action)
        if steady - self._anchor_kept >= ANCHOR_PERIOD and self.clock.trusted:
            runner.changed = True  # the trusted time kept now and then, for the next boot
        if runner.changed:
            self._keep()

    def _act(self, action):
        send = action.get('send')
        if send == 'cast_plan':
            self.plan_pub.publish(String(data=action['text']))
        elif send == 'depth_command':
            self.depth_pub.publish(Float64(data=float(action['value'])))
        elif send == 'tare':
            self.tare_pub.publish(Empty())
        elif action.get('log') == 'warning':
            self.get_logger().warning(action['text'])
        else:
            self.get_logger().info(action['text'])

    def _keep(self):
        """Write the progress (and the mission) to the state file, and publish mission_state."""
        runner = self.runner
        if runner is not None:
            steady = now_seconds(self)
            anchor = self.clock.anchor(steady)
            error = self.store.write({'mission': runner.mission.data,
                                      'progress': runner.progress(), **self.kept,
                                      **({'clock': anchor} if anchor else {})})
            if anchor:
                self._anchor_kept = steady
            if error:
                self.warnings.warn('state', f'mission progress not kept: {error} (a restart '
                                   'now would not know it)')
            runner.changed = False
        self._publish_state()

    def _publish_state(self):
        state = mission_state(self.runner, self.utc_or_wall(), now_seconds(self), self.clock)
        self.state_pub.publish(String(data=json.dumps(state)))


def main(args=None):
    """Entry point of ``ros2 run tether_mpc mission``."""
    return run(MissionNode, args)
