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
``shore_link``: the buoy's bridge to shore over MQTT (telemetry out, checked commands in).

Usage::

    shore_link --ros-args -p mqtt_ca_file:=ca.crt -p mqtt_password_file:=secret
        [-p mqtt_host:=broker.example -p mqtt_port:=8883] [-r __ns:=/buoy3]

Publishes under ``tether/<buoy_id>/`` (docs/ashore.md): ``telemetry`` (a compact summary every
``telemetry_period``: depth, setpoint, cast state, safety state, controller status; retained),
``event`` (a hold begun, a hold ended with its scores, a safety change), ``reply`` (the answer to
each command; retained) and ``status`` (online, or offline by the Last Will; retained).
Telemetry, events and replies go through a disk outbox first and leave it only once the broker
acknowledged them, in order, whatever happens to the link or to this process.

Takes commands on ``tether/<buoy_id>/cmd`` (depth, cast, stop, release, tare): each is checked
(schema and size, freshness, the sender's sequence number, the depth envelope) before it is
published on the buoy's topic (``depth_command``, ``cast_plan``, ``winch/stop``, ``tare``); the
answer of the node that takes it (``command_result``) is relayed in the reply. Every command,
taken or not, gets exactly one reply. DDS stays on the buoy: this node is the only way in.
"""

import json
import math
import os
import sqlite3
import time

from std_msgs.msg import Bool
from std_msgs.msg import Empty
from std_msgs.msg import Float64
from std_msgs.msg import String

from .clock import now_seconds
from .process import run
from .qos import COMMAND_QOS
from .qos import LATCHED_QOS
from .qos import RESULT_QOS
from .qos import SENSOR_QOS
from .settings_node import SettingsNode
from .settings_node import StartupError
from .trajectory_publisher import plan_digest
from .winch_command import TAKER
from ..core.cast_state import parse_cast_state
from ..core.holds import HOLD
from ..core.holds import parse_hold_event
from ..core.json_text import json_object
from ..core.node_settings import MqttSettings
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import ShoreLinkSettings
from ..core.safety import check_depth
from ..core.safety import parse_safety
from ..core.settings import DepthEnvelope
from ..core.settings import WinchLimits
from ..core.shore_protocol import CAST
from ..core.shore_protocol import check_envelope
from ..core.shore_protocol import check_fresh
from ..core.shore_protocol import check_name
from ..core.shore_protocol import CMD
from ..core.shore_protocol import COMMAND_TOPIC
from ..core.shore_protocol import CommandRefused
from ..core.shore_protocol import DEPTH
from ..core.shore_protocol import encode
from ..core.shore_protocol import EVENT
from ..core.shore_protocol import hold_event
from ..core.shore_protocol import hold_scores
from ..core.shore_protocol import parse_command
from ..core.shore_protocol import REPLY
from ..core.shore_protocol import reply
from ..core.shore_protocol import safety_event
from ..core.shore_protocol import SequenceBook
from ..core.shore_protocol import STATUS
from ..core.shore_protocol import STOP
from ..core.shore_protocol import TARE
from ..core.shore_protocol import TELEMETRY
from ..core.shore_protocol import telemetry
from ..core.shore_protocol import topic
from ..core.trajectory import HOLDING
from ..core.trajectory import TrajectorySettings
from ..io.mqtt import ACK
from ..io.mqtt import CONNECTED
from ..io.mqtt import DISCONNECTED
from ..io.mqtt import FAILED
from ..io.mqtt import Forwarder
from ..io.mqtt import LinkError
from ..io.mqtt import MESSAGE
from ..io.mqtt import MqttLink
from ..io.mqtt import read_secret
from ..io.outbox import Outbox

# How often the link's events are taken and the outbox handed on, s.
PUMP_PERIOD = 0.05
# Longest ROS text read from winch/safety, controller_status or command_result (real: < 400).
MAX_ROS_TEXT = 4096
# Fields of a node's answer relayed in a reply, each cut to this many characters.
MAX_ANSWER_TEXT = 200


def default_outbox_path(buoy):
    """Return where the outbox lives when ``outbox_path`` is empty."""
    home = os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')
    return os.path.join(home, 'tether_mpc', f'shore_{buoy}.sqlite3')


def _json_object(text):
    """Return the JSON object of a ROS text message, or None for anything else."""
    try:
        return json_object(text, 'message', MAX_ROS_TEXT)
    except ValueError:
        return None


def _trimmed(answer):
    """Return a node's answer with only short plain values (it goes over a paid link)."""
    kept = {}
    for key, value in list(answer.items())[:16]:
        if isinstance(value, str):
            kept[str(key)[:40]] = value[:MAX_ANSWER_TEXT]
        elif isinstance(value, (bool, int)) or (isinstance(value, float) and math.isfinite(value)):
            kept[str(key)[:40]] = value
        elif isinstance(value, list):
            kept[str(key)[:40]] = [str(item)[:80] for item in value[:8]]
    return kept


class ShoreLinkNode(SettingsNode):
    """Telemetry and events to the broker through the outbox; checked commands from it."""

    NAME = 'shore_link'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        mqtt = self.settings[MqttSettings]
        shore = self.settings[ShoreLinkSettings]
        self.buoy = mqtt.buoy_id or self.get_namespace().strip('/').split('/')[-1]
        try:
            check_name(self.buoy)
        except ValueError as error:
            raise StartupError(f'{self.NAME}: {error}: set buoy_id, or run in a namespace '
                               '(-r __ns:=/buoy3)') from None
        if not mqtt.mqtt_ca_file:
            raise StartupError(f'{self.NAME}: mqtt_ca_file is required: the link is TLS only')
        if not mqtt.mqtt_password_file:
            raise StartupError(f'{self.NAME}: mqtt_password_file is required (the password is '
                               'read from a file, never given as a parameter)')
        try:
            password = read_secret(mqtt.mqtt_password_file)
        except LinkError as error:
            raise StartupError(f'{self.NAME}: {error}') from None
        path = shore.outbox_path or default_outbox_path(self.buoy)
        try:
            self.outbox = Outbox(path, shore.outbox_capacity)
        except (OSError, sqlite3.Error) as error:
            raise StartupError(f'{self.NAME}: cannot open the outbox {path}: {error}') from None
        self.sequences = SequenceBook(self.outbox.sender_sequences())
        self.topics = {kind: topic(self.buoy, kind)
                       for kind in (TELEMETRY, EVENT, REPLY, STATUS, CMD)}
        self._started = time.time()
        offline = encode({'state': 'offline', 't': round(self._started, 3),
                          'seq': self.outbox.last_seq})
        try:
            self.link = MqttLink(
                f'tether-buoy-{self.buoy}', mqtt.mqtt_host, mqtt.mqtt_port, mqtt.mqtt_ca_file,
                mqtt.mqtt_username or self.buoy, password, mqtt.mqtt_keepalive,
                (mqtt.reconnect_min, mqtt.reconnect_max), (self.topics[STATUS], offline),
                (self.topics[CMD],))
        except LinkError as error:
            raise StartupError(f'{self.NAME}: {error}') from None
        self.forwarder = Forwarder(self.outbox, self.link)
        self.depth = None
        self.setpoint = None
        self.cast = None
        self.safety = None
        self.controller = None
        self.mission = None
        self.hold = None  # (plan, segment) of the hold in progress, to say it began once
        self._pending = []  # commands published on ROS, waiting for their node's answer
        self._command_pubs = {
            'depth_command': self.create_publisher(Float64, 'depth_command', COMMAND_QOS),
            'cast_plan': self.create_publisher(String, 'cast_plan', COMMAND_QOS),
            'winch/stop': self.create_publisher(Bool, 'winch/stop', COMMAND_QOS),
            'tare': self.create_publisher(Empty, 'tare', COMMAND_QOS)}
        self.create_subscription(Float64, 'depth', self.on_depth, SENSOR_QOS)
        self.create_subscription(Float64, 'depth_setpoint', self.on_setpoint, COMMAND_QOS)
        self.create_subscription(String, 'cast_state', self.on_cast_state, LATCHED_QOS)
        self.create_subscription(String, 'winch/safety', self.on_safety, LATCHED_QOS)
        self.create_subscription(String, 'controller_status', self.on_controller, LATCHED_QOS)
        self.create_subscription(String, 'mission_state', self.on_mission, LATCHED_QOS)
        self.create_subscription(String, 'command_result', self.on_result, RESULT_QOS)
        self.create_subscription(String, 'hold_event', self.on_hold_event, RESULT_QOS)
        self._telemetry_timer = self.create_timer(shore.telemetry_period, self.send_telemetry)
        self.create_timer(PUMP_PERIOD, self.pump)
        self.link.start()
        self.get_logger().info(
            f'buoy {self.buoy}: MQTT over TLS to {mqtt.mqtt_host}:{mqtt.mqtt_port} as '
            f'{mqtt.mqtt_username or self.buoy}; telemetry every {shore.telemetry_period:g} s; '
            f'outbox {path} ({len(self.outbox)} waiting, {self.outbox.dropped} dropped so far)')

    def apply_settings(self, changed):
        shore = changed.get(ShoreLinkSettings)
        if shore is not None and shore.telemetry_period != (
                self.settings[ShoreLinkSettings].telemetry_period):
            self._telemetry_timer.cancel()
            self.destroy_timer(self._telemetry_timer)
            self._telemetry_timer = self.create_timer(shore.telemetry_period,
                                                      self.send_telemetry)

    # What the buoy says ------------------------------------------------------------------
    def _queue(self, kind, build, retain=False):
        """Write a message to the outbox (on disk before it is sent); return its seq."""
        try:
            return self.outbox.append(self.topics[kind], build, retain)[1]
        except sqlite3.Error as error:
            self.warnings.warn('outbox', f'outbox write failed ({error}): a {kind} message is '
                               'lost')
            return None

    def send_telemetry(self):
        self._queue(TELEMETRY, lambda seq, dropped: encode(telemetry(
            seq, time.time(), self.depth, self.setpoint, self.cast, self.safety,
            self.controller, dropped, self.mission)), retain=True)

    def _checked_depth(self, message, what):
        """Return the depth a message carries (m), or None, refused with a warning."""
        try:
            return check_depth(message.data)
        except ValueError as error:  # a NaN would make the telemetry invalid JSON
            self.warnings.warn(what, f'{what} refused: {error}')
            return None

    def on_depth(self, message):
        depth = self._checked_depth(message, 'depth')
        if depth is None:
            return
        self.depth = depth

    def on_setpoint(self, message):
        setpoint = self._checked_depth(message, 'depth_setpoint')
        if setpoint is not None:
            self.setpoint = setpoint

    def on_cast_state(self, message):
        try:
            state = parse_cast_state(message.data)
        except ValueError as error:
            self.warnings.warn('cast_state', f'cast_state refused: {error}')
            return
        self.cast = state
        key = (state['plan'], state['segment']) if state['state'] == HOLDING else None
        if key is not None and key != self.hold:
            self._queue(EVENT, lambda seq, _: encode(hold_event('hold_begun', seq, time.time(),
                                                                state)))
        self.hold = key

    def on_hold_event(self, message):
        # The planner scores every hold from the depths it heard: one place for hold figures.
        try:
            hold = parse_hold_event(message.data)
        except ValueError as error:
            self.warnings.warn('hold_event', f'hold_event refused: {error}')
            return
        if hold['event'] == HOLD:
            scores = hold_scores(hold)
            self._queue(EVENT, lambda seq, _: encode(hold_event('hold_ended', seq, time.time(),
                                                                hold, scores)))

    def on_safety(self, message):
        try:
            safety = parse_safety(message.data)
        except ValueError as error:
            self.warnings.warn('safety', f'winch/safety refused: {error}')
            return
        old = self.safety
        self.safety = {'state': safety['state'][:120], 'latched': safety['latched']}
        if old != self.safety:
            self._queue(EVENT, lambda seq, _: encode(safety_event(seq, time.time(), safety)))

    def on_controller(self, message):
        status = _json_object(message.data)
        if status is None:
            self.warnings.warn('controller_status', 'controller_status refused: not a JSON '
                               'object')
            return
        rate = status.get('command_hz')
        finite = (isinstance(rate, (int, float)) and not isinstance(rate, bool)
                  and math.isfinite(rate))
        self.controller = {'state': str(status.get('state'))[:60],
                           'command_hz': float(rate) if finite else None}

    def on_mission(self, message):
        state = _json_object(message.data)
        if state is None or not isinstance(state.get('state'), str):
            self.warnings.warn('mission_state', 'mission_state refused: not a JSON object with '
                               'a state')
            return
        self.mission = {'state': state['state']}

    # The link ----------------------------------------------------------------------------
    def pump(self):
        acks = []
        for kind, detail in self.link.events():
            if kind == ACK:
                acks.append(detail)
            elif kind == MESSAGE:
                name, payload, retained = detail
                if name == self.topics[CMD]:
                    self.on_command(payload, retained)
            elif kind == CONNECTED:
                self.get_logger().info(f'connected to the broker; {len(self.outbox)} message(s)'
                                       ' to send')
                self.link.publish(self.topics[STATUS], encode(
                    {'state': 'online', 't': round(time.time(), 3), 'seq': self.outbox.last_seq,
                     'since': round(self._started, 3)}), retain=True)
            elif kind in (FAILED, DISCONNECTED):
                self.warnings.warn('link', f'broker link: {detail}; the outbox keeps '
                                   f'{len(self.outbox)} message(s) until it is back')
        try:
            self.forwarder.on_ack(acks)
            self.forwarder.pump()
        except sqlite3.Error as error:
            # Sent again later: what is not removed from the outbox is not lost.
            self.warnings.warn('outbox', f'outbox read or removal failed: {error}')
        self._expire(now_seconds(self))

    # Commands ----------------------------------------------------------------------------
    def _reply(self, command, accepted, reason, answer=None):
        if not accepted:
            self.warnings.warn('command', f'shore command refused: {reason}')
        else:
            self.get_logger().info(f'shore command {command["command"]} from '
                                   f'{command["sender"]} (seq {command["seq"]}) taken')
        self._queue(REPLY, lambda seq, _: encode(reply(seq, time.time(), command, accepted,
                                                       reason, answer)), retain=True)

    def on_command(self, payload, retained=False):
        """Check one command from shore; publish it on ROS, or reply why not."""
        shore = self.settings[ShoreLinkSettings]
        try:
            command = parse_command(payload, shore.command_max_bytes)
            if retained:
                raise CommandRefused('a retained command is not taken (it would run again on '
                                     'every connect): publish commands without retain',
                                     command['sender'], command['seq'], command['command'])
            check_fresh(command, time.time(), shore.command_window)
            self.sequences.check(command)
            # Taken as this sender's newest before anything moves: a restart cannot replay it.
            self.outbox.take_sender_sequence(command['sender'], command['seq'])
            self.sequences.take(command)
            plan = check_envelope(command, self.settings[DepthEnvelope],
                                  self.settings[WinchLimits], self.settings[TrajectorySettings])
        except CommandRefused as refusal:
            self._reply(refusal, False, str(refusal))
            return
        except sqlite3.Error as error:
            self._reply(command, False, f'the buoy cannot store the sequence number ({error}): '
                        'nothing moved')
            return
        self._publish(command, plan)

    def _publish(self, command, plan):
        ros_topic = COMMAND_TOPIC[command['command']]
        taker = TAKER[ros_topic]
        name = command['command']
        if name == DEPTH:
            message = Float64(data=command[DEPTH])
            match = (lambda value: lambda answer: answer.get('value') == value)(command[DEPTH])
        elif name == CAST:
            text = json.dumps(plan, allow_nan=False)
            message = String(data=text)
            match = (lambda digest: lambda answer: answer.get('plan_hash') == digest)(
                plan_digest(text))
        elif name == TARE:
            message = Empty()
            match = (lambda answer: True)
        else:
            value = name == STOP
            message = Bool(data=value)
            match = (lambda value: lambda answer: answer.get('value', value) == value)(value)
        if not (self._has(self.get_subscriptions_info_by_topic(
                self.resolve_topic_name(ros_topic)), taker)
                and self._has(self.get_publishers_info_by_topic(
                    self.resolve_topic_name('command_result')), taker)):
            self._reply(command, False, f'{taker} does not listen on {ros_topic}: nothing moved')
            return
        self._pending.append({'command': command, 'topic': ros_topic, 'taker': taker,
                              'match': match,
                              'deadline': now_seconds(self)
                              + self.settings[ShoreLinkSettings].reply_timeout})
        self._command_pubs[ros_topic].publish(message)

    def _has(self, endpoints, name):
        return any(info.node_name == name and info.node_namespace == self.get_namespace()
                   for info in endpoints)

    def on_result(self, message):
        answer = _json_object(message.data)
        if answer is None:
            return
        for pending in self._pending:
            if (answer.get('node') == pending['taker']
                    and answer.get('command') == pending['topic'] and pending['match'](answer)):
                self._pending.remove(pending)
                self._reply(pending['command'], bool(answer.get('accepted')),
                            str(answer.get('reason', '')), _trimmed(answer))
                return

    def _expire(self, now):
        for pending in [p for p in self._pending if now > p['deadline']]:
            self._pending.remove(pending)
            timeout = self.settings[ShoreLinkSettings].reply_timeout
            self._reply(pending['command'], False, f'no answer from {pending["taker"]} in '
                        f'{timeout:g} s: the command may not have been taken')

    def stop_safely(self):
        """Say offline (retained) and leave the broker cleanly; the outbox is on disk."""
        for pending in self._pending:  # answered now, sent at the next start if not before
            self._reply(pending['command'], False, f'shore_link stopped before '
                        f'{pending["taker"]} answered: the command may have been taken')
        self._pending.clear()
        try:
            self.forwarder.pump()
            self.link.stop(last=(self.topics[STATUS], encode(
                {'state': 'offline', 't': round(time.time(), 3), 'seq': self.outbox.last_seq,
                 'since': round(self._started, 3)})))
        finally:
            self.outbox.close()


def main(args=None):
    """Entry point of ``ros2 run tether_mpc shore_link``."""
    return run(ShoreLinkNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
