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
``foxglove_bridge``: the buoy's topics, live, in Foxglove (optional; not part of a stack).

Serves the namespaced topics named by ``foxglove_topics`` (depth, setpoint, pulse rate, cable
out, cast, controller, safety and mission state, hold events by default) over the Foxglove
WebSocket protocol, through Foxglove's own SDK (``foxglove-sdk``), on ``foxglove_host``
(127.0.0.1 by default) and ``foxglove_port``. Each is a JSON channel named by its full ROS
topic (``/b1/depth``): a ``Float64`` as ``{"data": x}``, a ``String`` holding a JSON object as
that object (else ``{"data": text}``). Open Foxglove, "Open connection", Foxglove WebSocket,
``ws://HOST:8765``, and load docs/foxglove_winch_layout.json.
"""

import math

import foxglove
from std_msgs.msg import Float64
from std_msgs.msg import String

from .clock import now_seconds
from .process import run
from .settings_node import SettingsNode
from .settings_node import StartupError
from .topics import STACK_TOPICS
from ..core.json_text import json_object
from ..core.node_settings import FoxgloveSettings
from ..core.node_settings import NODE_SETTINGS

# The JSON schema of each kind of channel.
NUMBER_SCHEMA = {'type': 'object', 'properties': {'data': {'type': 'number'}}}
OBJECT_SCHEMA = {'type': 'object'}
# Longest String message turned into JSON, characters (a cast plan is far smaller).
MAX_TEXT = 65536
TYPES = {'std_msgs/msg/Float64': (Float64, NUMBER_SCHEMA),
         'std_msgs/msg/String': (String, OBJECT_SCHEMA)}


def topic_names(text):
    """Return the topics of a ``foxglove_topics`` value; raise ValueError for one not served."""
    names = [name for name in text.replace(',', ' ').split() if name]
    for name in names:
        if name not in STACK_TOPICS or STACK_TOPICS[name][0] not in TYPES:
            servable = sorted(n for n, (kind, _) in STACK_TOPICS.items() if kind in TYPES)
            raise ValueError(f'foxglove_topics: {name!r} is not a Float64 or String topic of '
                             f'the stack (those are: {", ".join(servable)})')
    if not names:
        raise ValueError('foxglove_topics: no topic given')
    return names


def as_json(message):
    """Return the JSON object a Float64 or String message is served as."""
    if isinstance(message, Float64):
        value = float(message.data)
        return {'data': value if math.isfinite(value) else None}
    try:
        return json_object(message.data, 'message', MAX_TEXT)
    except ValueError:
        return {'data': message.data[:MAX_TEXT]}


class FoxgloveBridgeNode(SettingsNode):
    """A Foxglove WebSocket server with a JSON channel per bridged topic."""

    NAME = 'foxglove_bridge'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        settings = self.settings[FoxgloveSettings]
        try:
            names = topic_names(settings.foxglove_topics)
        except ValueError as error:
            raise StartupError(f'{self.NAME}: {error}') from None
        self.foxglove = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name=f'tether_mpc {self.get_namespace()}', host=settings.foxglove_host,
                port=settings.foxglove_port, context=self.foxglove)
        except Exception as error:  # the SDK's own error types, from its Rust core
            raise StartupError(f'{self.NAME}: cannot listen on {settings.foxglove_host}:'
                               f'{settings.foxglove_port}: {error}') from None
        self.channels = {}
        for name in names:
            kind, qos = STACK_TOPICS[name]
            message_class, schema = TYPES[kind]
            full = self.resolve_topic_name(name)
            self.channels[name] = foxglove.Channel(full, schema=schema, message_encoding='json',
                                                   context=self.foxglove)
            self.create_subscription(message_class, name, self._forward(name), qos)
        self.get_logger().info(
            f'Foxglove WebSocket on ws://{settings.foxglove_host}:{self.server.port}: '
            f'{", ".join(self.resolve_topic_name(n) for n in names)}')

    def _forward(self, name):
        channel = self.channels[name]

        def callback(message):
            channel.log(as_json(message), log_time=int(now_seconds(self) * 1e9))
        return callback

    def stop_safely(self):
        self.server.stop()


def main(args=None):
    """Entry point of ``ros2 run tether_mpc foxglove_bridge``."""
    return run(FoxgloveBridgeNode, args)
