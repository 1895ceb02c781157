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
``player``: replay a bag's topics with their original timing.

Publishes the recorded (serialized) messages of the chosen ``topics`` at their recorded
times, scaled by ``rate``, skipping ``start_offset`` seconds, renamed by ``remap``
(``/run1/pressure:=pressure`` feeds a recording into a fresh stack in this node's namespace),
and again from the start with ``loop``. Exits when the bag has played (status 0).
"""

import os
import signal
import threading
import time

from .process import run
from .qos import COMMAND_QOS
from .recorder import split_names
from .settings_node import SettingsNode
from .settings_node import StartupError
from .topics import message_class
from .topics import STACK_TOPICS
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import PlayerSettings
from ..io.bag import raw_messages


def stack_qos(topic):
    """Return the QoS the stack uses for ``topic`` (any namespace), reliable if unknown."""
    for name, (_, qos) in STACK_TOPICS.items():
        if topic == name or topic.endswith('/' + name):
            return qos
    return COMMAND_QOS


def parse_remaps(text):
    """Parse ``FROM:=TO`` pairs; raise ValueError for a malformed one."""
    remaps = {}
    for item in split_names(text):
        source, sep, target = item.partition(':=')
        if not (sep and source and target):
            raise ValueError(f'remap {item!r}: expected FROM:=TO')
        remaps[source] = target
    return remaps


class PlayerNode(SettingsNode):
    """A bag's messages back onto topics, on time."""

    NAME = 'player'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        settings = self.settings[PlayerSettings]
        if not settings.bag:
            raise StartupError(f'{self.NAME}: set the bag parameter (-p bag:=FOLDER)')
        try:
            remaps = parse_remaps(settings.remap)
            wanted = split_names(settings.topics) or None
            self.messages = list(raw_messages(settings.bag, wanted))
        except Exception as error:  # rosbags and the parser raise their own; all refuse
            raise StartupError(f'{self.NAME}: cannot play {settings.bag}: {error}') from None
        if not self.messages:
            raise StartupError(f'{self.NAME}: nothing to play in {settings.bag}'
                               + (f' on {", ".join(wanted)}' if wanted else ''))
        self.publishers_by_topic = {}
        for topic, type_name, _, _ in self.messages:
            if topic not in self.publishers_by_topic:
                self.publishers_by_topic[topic] = self.create_publisher(
                    message_class(type_name), remaps.get(topic, topic), stack_qos(topic))
        self.played = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'playing {len(self.messages)} messages on {len(self.publishers_by_topic)} topic(s) '
            f'from {settings.bag} at {settings.rate:g}x' + (', looping' if settings.loop else ''))

    def _play(self):
        settings = self.settings[PlayerSettings]
        while min(p.get_subscription_count() for p in self.publishers_by_topic.values()) < (
                settings.wait_for_subscribers):
            if self._stop.wait(0.05):
                return
        if self._stop.wait(settings.start_delay):
            return
        first = self.messages[0][2] + int(settings.start_offset * 1e9)
        while not self._stop.is_set():
            start = time.monotonic()
            for topic, _, stamp, data in self.messages:
                if stamp < first:
                    continue
                delay = start + (stamp - first) * 1e-9 / settings.rate - time.monotonic()
                if delay > 0.0 and self._stop.wait(delay):
                    return
                self.publishers_by_topic[topic].publish(data)
                self.played += 1
            if not settings.loop:
                break
        self.get_logger().info(f'played {self.played} messages')
        os.kill(os.getpid(), signal.SIGINT)  # done: end the spin the usual way

    def stop_safely(self):
        self._stop.set()


def main(args=None):
    """Entry point of ``ros2 run tether_mpc player``."""
    return run(PlayerNode, args)
