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

Message times run on steady time within a bag, mapped to the ROS clock once, when the bag
starts: a step of the wall clock mid-cast neither stretches a bag nor puts it out of order.

With ``split`` ``cast`` there is one bag per cast,
``<output>/<YYYY-MM-DD>/<HHMMSS>-plan<N>-n<SEQ>`` (the UTC date and time the cast was first
heard, and the buoy's bag sequence number, which orders the bags; ``-untrusted`` at the end when
the clock was not trusted, ``clock_source``; the rules are :mod:`tether_mpc.core.disk`'s):
a plan with a new number on ``cast_state`` closes the bag and starts the next (a resumed plan
stays in its cast's bag); a cast's bag is closed ``cast_tail`` s after the cast is done, and
nothing is recorded between casts. At start and after each bag closes, the oldest bags under
``output`` are deleted until they total at most ``max_total_size`` (never the one being
written), the oldest by sequence number, never by the date in the name. The free space of
``output``'s disk is read every ``flush_period``: below ``min_free_space`` the bag is closed,
with a warning, and nothing is recorded (the recorder and the winch go on) until it is
``free_space_margin`` above again, from the next cast.
"""

import datetime
import os
from pathlib import Path
import re
import shutil
import time

import rclpy
from rclpy.duration import Duration
from rclpy.serialization import deserialize_message
from std_msgs.msg import Bool
from std_msgs.msg import String

from .clock import now_seconds
from .process import run
from .qos import COMMAND_QOS
from .qos import deep
from .qos import SENSOR_QOS
from .settings_node import SettingsNode
from .settings_node import StartupError
from .topics import message_class
from .topics import STACK_TOPICS
from ..core.cast_state import parse_cast_state
from ..core.clock_trust import ClockSettings
from ..core.clock_trust import SYSTEM
from ..core.clock_trust import TrustedTime
from ..core.disk import CastSplitter
from ..core.disk import CLOSE
from ..core.disk import FreeSpaceGate
from ..core.disk import MB
from ..core.disk import RESUME
from ..core.disk import START
from ..core.disk import STOP
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import RecorderSettings
from ..io.bag import BagWriteError
from ..io.bag import BagWriter
from ..io.bag_folders import enforce_total_size
from ..io.bag_folders import new_bag_path
from ..io.bag_folders import take_sequence
from ..io.system_clock import boot_id
from ..io.system_clock import clock_synchronised


# Topics whose listeners a run waits for before it starts (see the module docstring).
JOINED_LAST = ('depth_setpoint_preview', 'winch/cmd_vel')
RECORDING_FAILED = 3  # exit status: the bag could not be written
STOP_DELIVERY = 2.0  # s: how long the winch/stop of on_failure stop may take to be heard


def default_bag_root():
    """
    Return the absolute folder the bags go under when ``output`` is empty.

    ``$ROS_HOME/tether_mpc/bags`` (``$ROS_HOME`` defaults to ``~/.ros``, where ROS keeps its
    logs), never the folder the recorder happens to be started from.
    """
    home = os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')
    return os.path.abspath(os.path.join(home, 'tether_mpc', 'bags'))


def bag_output(output, split, now=None):
    """
    Return the absolute bag folder (``split`` none) or root folder (``split`` cast).

    ``output`` as given (a relative one made absolute against the current folder); empty:
    :func:`default_bag_root`, with one bag per start named by its local date and time
    (``<root>/<YYYYmmdd-HHMMSS>``) when not split.
    """
    if output:
        return os.path.abspath(output)
    if split:
        return default_bag_root()
    stamp = (now or datetime.datetime.now()).strftime('%Y%m%d-%H%M%S')
    return os.path.join(default_bag_root(), stamp)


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
        self.split = settings.split == 'cast'
        self.bag = None  # None with split cast between casts
        self.types = {}  # topic: type name, of every topic subscribed (for each new bag)
        self.bag_messages = 0  # messages written into the current bag
        self._stamp_from = self._stamp_origin()
        clock = self.settings[ClockSettings]
        self.clock = TrustedTime(clock.clock_source, clock.max_clock_jump, boot=boot_id())
        self.check_clock()
        output = bag_output(settings.output, self.split)
        if self.split:
            self._start_split(output, settings)
        else:
            try:
                self.bag = BagWriter(output, settings.storage)
            except Exception as error:  # rosbags raises its own errors; all: "cannot write"
                raise StartupError(f'{self.NAME}: cannot create bag {output}: {error}') from None
        self.output = output
        wanted = split_names(settings.topics) or list(STACK_TOPICS)
        self.pending = {self.resolve_topic_name(name): name for name in wanted}
        self.cast_topic = self.resolve_topic_name('cast_state')
        if self.split and self.cast_topic not in self.pending:
            # Not recorded, but heard: it says when a cast starts.
            self.create_subscription(String, 'cast_state', self._cast_state,
                                     STACK_TOPICS['cast_state'][1], raw=True)
        self.counts = {}
        self.streams = []  # sensor topics, to be heard before JOINED_LAST is joined
        self.last_joined = {t: n for t, n in self.pending.items() if n in JOINED_LAST}
        for topic in self.last_joined:
            del self.pending[topic]
        self.started = now_seconds(self)
        self.subscribe_known()
        self.create_timer(settings.flush_period, self.flush)
        self._join_timer = self.create_timer(0.1, self.join_last) if self.last_joined else None
        if self.split:
            self.get_logger().info(
                f'recording {len(wanted)} topic(s), one bag per cast, into {output}/<YYYY-MM-DD>/'
                f'<HHMMSS>-plan<N>-n<SEQ> ({settings.storage})')
        else:
            self.get_logger().info(f'recording {len(wanted)} topic(s) into {output} '
                                   f'({settings.storage})')

    def _start_split(self, root, settings):
        """Set up one bag per cast under ``root``: the rules, the bound, the free space."""
        try:
            root_path = Path(root)
            root_path.mkdir(parents=True, exist_ok=True)
            shutil.disk_usage(root_path)
        except OSError as error:
            raise StartupError(f'{self.NAME}: cannot use bag folder {root}: '
                               f'{error.strerror or error}') from None
        self.root = root_path
        self.splitter = CastSplitter(settings.cast_tail)
        self.gate = FreeSpaceGate(settings.min_free_space * MB, settings.free_space_margin * MB)
        self.max_bytes = settings.max_total_size * MB
        self.enforce_bound()
        self.check_free_space()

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
            self.types[topic] = type_name
            if self.bag is not None:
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
        cast_state = self.split and topic == self.cast_topic

        def write(data):
            if cast_state:
                self._cast_state(data)  # a new cast's first cast_state goes into its bag
            if self.bag is not None:
                try:
                    self.bag.write(topic, self._stamp(), data)
                except BagWriteError as error:
                    self._fail(error)
                self.bag_messages += 1
            self.counts[topic] += 1
        return write

    def check_clock(self):
        """Follow the trusted time (bag names); log each step of the wall clock, both times."""
        synced = self.clock.source == SYSTEM and clock_synchronised()
        for event in self.clock.update(time.time(), now_seconds(self), synced):
            if event['event'] == 'clock_step':
                self.get_logger().warning(event['text'] + ' (bags are ordered by their '
                                          'sequence numbers, not by their dates)')

    def flush(self):
        self.check_clock()
        if self.pending:
            self.subscribe_known()
        if self.split:
            if self.splitter.tick(now_seconds(self)) == CLOSE:
                self.close_bag(f'cast ended, cast_tail {self.splitter.tail:g} s')
            self.check_free_space()
        if self.bag is None:
            return
        try:
            self.bag.flush()
        except BagWriteError as error:
            self._fail(error)

    def _cast_state(self, data):
        """Split on a cast state (serialized std_msgs/String): a new cast, a new bag."""
        try:
            state = parse_cast_state(deserialize_message(data, String).data)
        except Exception as error:  # a malformed message of any kind: refused, never a crash
            self.warnings.warn('cast_state', f'cast_state refused: {error}')
            return
        if self.splitter.update(state, now_seconds(self)) != START:
            return
        self.close_bag(f'plan {state["plan"]} started')
        if not self.gate.open:
            self.get_logger().warning(
                f'plan {state["plan"]} ({state["source"]}) NOT recorded: free space under '
                f'min_free_space on {self.root} (recording starts again with the next cast '
                f'once {self.gate.resume_at / MB:.1f} MB are free)')
            return
        self.open_bag(state['plan'])

    def _stamp_origin(self):
        """Return (ROS clock ns, steady ns) now: where a bag's message times start."""
        return self.get_clock().now().nanoseconds, time.monotonic_ns()

    def _stamp(self):
        """Return a message's time, ns: steady since the bag started, from its ROS time then."""
        ros, steady = self._stamp_from
        return ros + (time.monotonic_ns() - steady)

    def open_bag(self, plan):
        """Start the bag of plan ``plan`` (its day folder made), every known topic in it."""
        self.check_clock()
        trusted = self.clock.trusted
        utc = self.clock.now if trusted else time.time()  # the day folder: trusted time
        path = self.root / f'plan{plan}'
        try:
            path = new_bag_path(self.root, utc, plan, take_sequence(self.root), trusted)
            path.parent.mkdir(parents=True, exist_ok=True)
            bag = BagWriter(path, self.settings[RecorderSettings].storage)
            for topic, type_name in self.types.items():
                bag.add_topic(topic, type_name)
        except Exception as error:  # rosbags raises its own errors; all: "cannot write"
            self._fail(f'cannot create bag {path}: {error}')
        self.bag, self.bag_messages = bag, 0
        self._stamp_from = self._stamp_origin()
        self.splitter.opened()
        self.get_logger().info(f'bag {path} started: plan {plan}'
                               + ('' if trusted else ' (the clock is not trusted: its date and '
                                  'time may be wrong; its sequence number orders it)'))
        self.enforce_bound()

    def close_bag(self, why):
        """Close the current bag, if any, saying why; then keep the bound."""
        if self.bag is None:
            return
        bag, self.bag = self.bag, None
        self.splitter.closed()
        try:
            bag.close()
        except BagWriteError as error:
            self._fail(error)
        self.get_logger().info(f'bag {bag.path} closed: {self.bag_messages} messages ({why})')
        self.enforce_bound()

    def enforce_bound(self):
        """Delete the oldest bags under the root until within max_total_size, each logged."""
        if self.max_bytes <= 0:
            return
        current = self.bag.path if self.bag is not None else None
        deleted, total, failed = enforce_total_size(self.root, self.max_bytes, current)
        for path, size in deleted:
            self.get_logger().info(
                f'deleted bag {path} ({size / MB:.3f} MB), the oldest: max_total_size '
                f'{self.max_bytes / MB:g} MB (bags under {self.root} now {total / MB:.3f} MB)')
        for path, reason in failed:
            self.warnings.warn('delete', f'cannot delete bag {path}: {reason}')
        if total > self.max_bytes and not failed:
            self.warnings.warn('bound', f'bags under {self.root} total {total / MB:.3f} MB, '
                               f'over max_total_size {self.max_bytes / MB:g} MB: the bag being '
                               'written is never deleted')

    def check_free_space(self):
        """Read the free space of the root's disk; close or allow recording by the floor."""
        try:
            free = shutil.disk_usage(self.root).free
        except OSError as error:
            self.warnings.warn('free', f'cannot read the free space of {self.root}: '
                               f'{error.strerror or error}')
            return
        change = self.gate.update(free)
        if change == STOP:
            self.get_logger().warning(
                f'recording stopped: {free / MB:.1f} MB free on {self.root}, under '
                f'min_free_space {self.gate.floor / MB:g} MB; the winch goes on; recording '
                f'starts again with the next cast once {self.gate.resume_at / MB:.1f} MB are '
                'free')
            self.close_bag('free space under min_free_space')
        elif change == RESUME:
            self.get_logger().warning(
                f'{free / MB:.1f} MB free on {self.root} again: recording starts with the '
                'next cast')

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
        if self.bag is None:
            self.get_logger().info(f'recorder stopped: no bag open under {self.output} at '
                                   f'{now_seconds(self):.1f} s')
            return
        if self.bag.failure is not None:
            return  # said in _fail: the bag stays as its last flush left it
        try:
            self.bag.close()
        except BagWriteError as error:
            self.get_logger().error(f'recording stopped: {error}; exiting with status '
                                    f'{RECORDING_FAILED}')
            raise RecordingFailed(str(error)) from None
        total = self.bag_messages if self.split else sum(self.counts.values())
        self.get_logger().info(f'bag {self.bag.path if self.split else self.output} closed: '
                               f'{total} messages at {now_seconds(self):.1f} s')


def main(args=None):
    """Entry point of ``ros2 run tether_mpc recorder``."""
    try:
        return run(RecorderNode, args)
    except RecordingFailed:
        rclpy.try_shutdown()  # the stop may have come from shutting down
        return RECORDING_FAILED
