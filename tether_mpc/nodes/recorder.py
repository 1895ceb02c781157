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
``recorder``: record the stack's topics into a rosbag2 bag (MCAP by default, or SQLite3).

Subscribes to each chosen topic as serialized messages and writes them with their receive
time. The bag is made readable on disk every ``flush_period`` (a SIGKILL loses at most that
much) and closed properly on Ctrl-C or SIGTERM; ``ros2 bag info`` / ``ros2 bag play`` read it.
Topics that are not of the stack (``topics`` may name any) are recorded once they appear, with
the type the graph reports. The topics a run waits on for its listeners, the setpoint preview
(``trajectory_publisher``'s ``wait_for_subscribers``) and ``winch/cmd_vel`` (``open_loop``'s
``--wait-for``), are joined last, once ``depth`` and ``winch/pulse_rate`` (which every stack
publishes) and every other sensor stream with a known publisher have been heard (or after
10 s): a cast or an open-loop run then starts only when the recording is complete.

A bag that cannot be written (a full disk) stops the recording: the bag stays as its last
complete flush left it, one error line says why (the bag, the error, what it keeps), and the
recorder exits with status :data:`RECORDING_FAILED` (3). With ``on_failure`` ``stop`` it first
sends ``winch/stop`` true (the operator-stop latch); with ``continue`` the winch goes on.
"""

import datetime
import re
import time

import rclpy
from rclpy.duration import Duration
from std_msgs.msg import Bool

from .clock import now_seconds
from .process import run
from .qos import COMMAND_QOS
from .qos import deep
from .qos import SENSOR_QOS
from .settings_node import SettingsNode
from .settings_node import StartupError
from .topics import message_class
from .topics import STACK_TOPICS
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import RecorderSettings
from ..io.bag import BagWriteError
from ..io.bag import BagWriter


# Topics whose listeners a run waits for before it starts (see the module docstring).
JOINED_LAST = ('depth_setpoint_preview', 'winch/cmd_vel')
RECORDING_FAILED = 3  # exit status: the bag could not be written
STOP_DELIVERY = 2.0  # s: how long the winch/stop of on_failure stop may take to be heard


class RecordingFailed(Exception):
    """The bag cannot be written; the recorder has said why and must exit."""


def split_names(text):
    """Split a parameter's list of names, separated by spaces or commas."""
    return [name for name in re.split(r'[\s,]+', text.strip()) if name]


class RecorderNode(SettingsNode):
    """Serialized messages to a bag, flushed as it goes."""

    NAME = 'recorder'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        settings = self.settings[RecorderSettings]
        output = settings.output or datetime.datetime.now().strftime('bags/%Y%m%d-%H%M%S')
        try:
            self.bag = BagWriter(output, settings.storage)
        except Exception as error:  # rosbags raises its own errors; all mean "cannot write"
            raise StartupError(f'{self.NAME}: cannot create bag {output}: {error}') from None
        self.output = output
        wanted = split_names(settings.topics) or list(STACK_TOPICS)
        self.pending = {self.resolve_topic_name(name): name for name in wanted}
        self.counts = {}
        self.streams = []  # sensor topics, to be heard before JOINED_LAST is joined
        self.last_joined = {t: n for t, n in self.pending.items() if n in JOINED_LAST}
        for topic in self.last_joined:
            del self.pending[topic]
        self.started = now_seconds(self)
        self.subscribe_known()
        self.create_timer(settings.flush_period, self.flush)
        self._join_timer = self.create_timer(0.1, self.join_last) if self.last_joined else None
        self.get_logger().info(f'recording {len(wanted)} topic(s) into {output} '
                               f'({settings.storage})')

    def subscribe_known(self):
        """Subscribe to every wanted topic whose type is known (the stack's, or the graph's)."""
        graph = dict(self.get_topic_names_and_types())
        for topic, relative in list(self.pending.items()):
            if relative in STACK_TOPICS:
                type_name, qos = STACK_TOPICS[relative]
            elif topic in graph:
                type_name, qos = graph[topic][0], SENSOR_QOS
            else:
                continue
            try:
                message_type = message_class(type_name)
            except ValueError as error:
                self.get_logger().warning(f'not recording {topic}: {error}')
                del self.pending[topic]
                continue
            self.bag.add_topic(topic, type_name)
            self.counts[topic] = 0
            if qos is SENSOR_QOS:
                self.streams.append(topic)
            # A deep queue: a recorder busy writing must not lose best-effort samples.
            self.create_subscription(message_type, topic, self._writer(topic), deep(qos),
                                     raw=True)
            del self.pending[topic]

    def join_last(self):
        """Join the JOINED_LAST topics once every published sensor stream has been heard."""
        always = {self.resolve_topic_name(name) for name in ('depth', 'winch/pulse_rate')}
        waiting = [t for t in self.streams if self.counts[t] == 0
                   and (t in always or self.count_publishers(t))]
        if waiting and now_seconds(self) - self.started < 10.0:
            return
        self.pending.update(self.last_joined)
        self.subscribe_known()
        self._join_timer.cancel()

    def _writer(self, topic):
        def write(data):
            try:
                self.bag.write(topic, self.get_clock().now().nanoseconds, data)
            except BagWriteError as error:
                self._fail(error)
            self.counts[topic] += 1
        return write

    def flush(self):
        if self.pending:
            self.subscribe_known()
        try:
            self.bag.flush()
        except BagWriteError as error:
            self._fail(error)

    def _fail(self, error):
        """Say why the recording stopped, stop the winch if so configured, and end the node."""
        if self.settings[RecorderSettings].on_failure == 'stop':
            winch = f'on_failure stop: {self._stop_winch()}'
        else:
            winch = 'on_failure continue: the winch goes on unrecorded'
        self.get_logger().error(f'recording stopped: {error}; {winch}; exiting with status '
                                f'{RECORDING_FAILED}')
        raise RecordingFailed(str(error))

    def _stop_winch(self):
        """Send winch/stop true (the operator-stop latch); return what became of it."""
        publisher = self.create_publisher(Bool, 'winch/stop', COMMAND_QOS)
        deadline = time.monotonic() + STOP_DELIVERY
        # A new publisher is heard only once discovery has matched it with the stepper.
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        listeners = publisher.get_subscription_count()
        if not listeners:
            return 'winch/stop true NOT delivered: nothing subscribes to it'
        publisher.publish(Bool(data=True))
        if not publisher.wait_for_all_acked(Duration(seconds=STOP_DELIVERY)):
            return f'winch/stop true sent to {listeners} subscriber(s), NOT acknowledged'
        return f'winch/stop true sent and acknowledged by {listeners} subscriber(s)'

    def stop_safely(self):
        if self.bag.failure is not None:
            return  # said in _fail: the bag stays as its last flush left it
        try:
            self.bag.close()
        except BagWriteError as error:
            self.get_logger().error(f'recording stopped: {error}; exiting with status '
                                    f'{RECORDING_FAILED}')
            raise RecordingFailed(str(error)) from None
        total = sum(self.counts.values())
        self.get_logger().info(f'bag {self.output} closed: {total} messages at '
                               f'{now_seconds(self):.1f} s')


def main(args=None):
    """Entry point of ``ros2 run tether_mpc recorder``."""
    try:
        return run(RecorderNode, args)
    except RecordingFailed:
        rclpy.try_shutdown()  # the stop may have come from shutting down
        return RECORDING_FAILED
