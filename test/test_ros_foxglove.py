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
The Foxglove bridge as a Foxglove client sees it: channels advertised, depth delivered.

A WebSocket client (aiohttp) speaks the Foxglove WebSocket protocol to a running
``foxglove_bridge`` process in namespace /b1: it reads the advertised channels, subscribes
to depth and cast state, and decodes the binary message frames (opcode 1, subscription id,
log time, JSON payload) of depths a probe publishes. Marked ``ros``: it starts a node.
"""

import asyncio
import json
from pathlib import Path
import re
import struct

import aiohttp
import pytest
from std_msgs.msg import Float64
from std_msgs.msg import String
from tether_mpc.core.node_settings import FOXGLOVE_TOPICS
from tether_mpc.nodes.foxglove_bridge import topic_names
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.nodes.qos import SENSOR_QOS
from tether_mpc.stack import scaled
from tether_mpc.tools.broker import free_port

pytestmark = pytest.mark.ros

LAYOUT = Path(__file__).resolve().parents[1] / 'docs' / 'foxglove_winch_layout.json'
SUBPROTOCOLS = ('foxglove.sdk.v1', 'foxglove.websocket.v1')
MESSAGE_DATA = 1  # the opcode of a binary message frame


def test_the_topics_served_are_the_stacks_numbers_and_json_texts():
    assert topic_names('depth, cast_state') == ['depth', 'cast_state']
    for bad in ('', 'buoy/imu', 'nothing'):
        with pytest.raises(ValueError, match='foxglove_topics'):
            topic_names(bad)


def test_the_winch_layout_shows_only_topics_the_bridge_serves():
    text = LAYOUT.read_text()
    json.loads(text)
    shown = set(re.findall(r'"/b1/([a-z_/]+?)(?:\.data)?"', text))
    assert shown and shown <= set(topic_names(FOXGLOVE_TOPICS)), shown


async def watch(port, probe, depth, cast):
    """Return the advertised channels and the depths and cast states received."""
    url = f'ws://127.0.0.1:{port}'
    async with aiohttp.ClientSession() as session:
        for _ in range(int(scaled(100))):  # the node may still be starting
            try:
                socket = await session.ws_connect(url, protocols=SUBPROTOCOLS)
                break
            except aiohttp.ClientError:
                await asyncio.sleep(0.1)
        else:
            raise AssertionError(f'no Foxglove server on {url}')
        async with socket:
            assert socket.protocol in SUBPROTOCOLS
            channels = {}
            while not {'/b1/depth', '/b1/cast_state'} <= set(channels):
                frame = await asyncio.wait_for(socket.receive(), scaled(10))
                if frame.type == aiohttp.WSMsgType.TEXT:
                    message = json.loads(frame.data)
                    if message['op'] == 'advertise':
                        channels.update({c['topic']: c for c in message['channels']})
            await socket.send_str(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': 1, 'channelId': channels['/b1/depth']['id']},
                {'id': 2, 'channelId': channels['/b1/cast_state']['id']}]}))
            received = {1: [], 2: []}
            value = 0.0
            while len(received[1]) < 5 or not received[2]:
                value += 0.1
                depth.publish(Float64(data=value))
                cast.publish(String(data='{"state": "holding", "plan": 3}'))
                try:
                    frame = await asyncio.wait_for(socket.receive(), 0.1)
                except asyncio.TimeoutError:
                    continue
                if frame.type == aiohttp.WSMsgType.BINARY and frame.data[0] == MESSAGE_DATA:
                    subscription, stamp = struct.unpack_from('<IQ', frame.data, 1)
                    assert stamp > 0
                    received[subscription].append(json.loads(frame.data[13:]))
                assert value < scaled(200), 'too few messages delivered'
            return channels, received


def test_a_foxglove_client_sees_the_channels_and_the_depth(start_stack):
    port = free_port()
    stack, probe = start_stack('/b1', nodes=('foxglove_bridge',),
                               sets=[f'foxglove_bridge.foxglove_port={port}'])
    depth = probe.publisher(Float64, 'depth', SENSOR_QOS)
    cast = probe.publisher(String, 'cast_state', LATCHED_QOS)
    try:
        channels, received = asyncio.run(watch(port, probe, depth, cast))
    except AssertionError:
        raise AssertionError(stack.log('foxglove_bridge')) from None
    assert {'/b1/depth', '/b1/depth_setpoint', '/b1/winch/pulse_rate', '/b1/cast_state',
            '/b1/winch/safety', '/b1/mission_state'} <= set(channels)
    assert channels['/b1/depth']['encoding'] == 'json'
    assert json.loads(channels['/b1/depth']['schema'])['properties']['data'] == {
        'type': 'number'}
    values = [m['data'] for m in received[1]]
    assert values == sorted(values) and all(v > 0 for v in values)
    assert received[2][-1] == {'state': 'holding', 'plan': 3}
    assert 'Foxglove WebSocket on ws://127.0.0.1:' in stack.log('foxglove_bridge')
