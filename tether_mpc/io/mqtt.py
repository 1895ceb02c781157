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
The MQTT client of the shore link and the shore tool: TLS, an account, reconnect, QoS 1.

:class:`MqttLink` wraps a paho-mqtt 2 client: TLS only (the broker's certificate checked
against a CA file), a user name and a password (read from a file by :func:`read_secret`, never
from a command line), an optional retained Last Will, subscriptions made again on every
connect, and a reconnect loop with exponential back-off on a thread of its own. What happens
on that thread reaches the caller as events (:meth:`MqttLink.events`), so the caller acts on
them on its own thread. :class:`Forwarder` sends an :class:`~tether_mpc.io.outbox.Outbox` in
order and removes each message once the broker acknowledged it (PUBACK).
"""

import os
import queue
import ssl
import threading
import time

import paho.mqtt.client as paho

from .params import read_text

# Messages handed to the client and not yet acknowledged, at most (MQTT's usual in-flight
# window): enough to fill a slow link, little to send again after a reconnect.
WINDOW = 20
# Longest secret file read, bytes.
MAX_SECRET_BYTES = 4096
CONNECTED = 'connected'
DISCONNECTED = 'disconnected'
FAILED = 'failed'       # a connection attempt that did not succeed (the reason says why)
MESSAGE = 'message'
ACK = 'ack'
SUBSCRIBED = 'subscribed'


class LinkError(Exception):
    """The link cannot be set up as asked (a missing CA file, an unreadable secret)."""


def read_secret(path):
    """
    Return the secret (a password) held in file ``path``, without its line end.

    The file should be readable by its owner only; a secret is never logged or put in an error.
    """
    secret = read_text(path, 'password file', MAX_SECRET_BYTES, LinkError).rstrip('\r\n')
    if not secret:
        raise LinkError(f'password file {path} is empty')
    return secret


def _reason(code):
    try:
        return str(code.getName()) if hasattr(code, 'getName') else paho.error_string(code)
    except (AttributeError, TypeError, ValueError):
        return str(code)


class MqttLink:
    """
    One MQTT connection over TLS, kept up with back-off, its events queued for the caller.

    Parameters
    ----------
    client_id : str
        The MQTT client id (the broker drops an older connection of the same id).
    host : str
        The broker's host name or address (the certificate must name it).
    port : int
        Its TLS port.
    ca_file : str
        The CA certificate (PEM) the broker's certificate must be signed by.
    username : str
        The account.
    password : str
        Its password (from :func:`read_secret`).
    keepalive : float
        MQTT keep-alive, s: a silent link is found dead after about 1.5 times this.
    reconnect : tuple of float
        ``(first, longest)`` wait between connection attempts, s, doubling after each failure.
    will : tuple, optional
        ``(topic, payload)`` the broker publishes, retained, if the link dies.
    subscriptions : sequence of str, optional
        Topics (QoS 1) subscribed on every connect.
    clean : bool
        A clean session; False keeps the subscriptions' messages queued at the broker while
        this client id is away (the shore log).
    handler : callable, optional
        ``handler(topic, payload, retained)`` called on the client's thread for each message
        received, before the broker is acknowledged (a writer that must have it on disk
        first); otherwise messages arrive as events. If it raises, that message is not
        acknowledged and the link stops (:attr:`fatal` says why).

    """

    def __init__(self, client_id, host, port, ca_file, username, password, keepalive=30.0,
                 reconnect=(1.0, 30.0), will=None, subscriptions=(), clean=True, handler=None):
        if not ca_file or not os.path.isfile(ca_file):
            raise LinkError(f'TLS only: the CA file {ca_file!r} is missing')
        self.host = host
        self.port = int(port)
        self.keepalive = max(int(round(keepalive)), 1)
        self.reconnect = (float(reconnect[0]), float(reconnect[1]))
        self.subscriptions = tuple(subscriptions)
        self.handler = handler
        self.connected = False
        self.last_failure = None
        self.fatal = None  # why the link stopped by itself (a handler failed), or None
        self._events = queue.Queue()
        self._stop = threading.Event()
        self._thread = None
        client = paho.Client(paho.CallbackAPIVersion.VERSION2, client_id=client_id,
                             clean_session=clean, protocol=paho.MQTTv311)
        try:
            client.tls_set(ca_certs=ca_file, cert_reqs=ssl.CERT_REQUIRED,
                           tls_version=ssl.PROTOCOL_TLS_CLIENT)
        except (OSError, ssl.SSLError, ValueError) as error:
            raise LinkError(f'cannot use the CA file {ca_file}: {error}') from None
        client.username_pw_set(username, password)
        if will is not None:
            client.will_set(will[0], will[1], qos=1, retain=True)
        client.max_inflight_messages_set(WINDOW)
        client.on_connect = self._on_connect
        client.on_disconnect = self._on_disconnect
        client.on_publish = self._on_publish
        client.on_message = self._on_message
        client.on_subscribe = self._on_subscribe
        # Our own thread runs the network loop. Without a registered write callback, paho
        # would write a publish to the socket from the caller's thread, interleaved with the
        # loop's own writes (the broker then drops the link: "protocol error"). With one,
        # publish only queues the packet and wakes the loop, which writes it.
        client.on_socket_register_write = self._wake_loop
        self.client = client

    def _on_connect(self, client, userdata, flags, reason, properties):
        if reason.is_failure:
            self.last_failure = f'refused by the broker: {_reason(reason)}'
            self._events.put((FAILED, self.last_failure))
            return
        self.connected = True
        self.last_failure = None
        for name in self.subscriptions:
            client.subscribe(name, qos=1)
        self._events.put((CONNECTED, None))

    def _on_disconnect(self, client, userdata, flags, reason, properties):
        was = self.connected
        self.connected = False
        if was:
            self._events.put((DISCONNECTED, _reason(reason)))

    def _wake_loop(self, client, userdata, sock):
        pass  # the loop thread writes what is queued: publish woke it through its socket pair

    def _on_publish(self, client, userdata, mid, reason, properties):
        self._events.put((ACK, mid))

    def _on_message(self, client, userdata, message):
        if self.handler is not None:
            self.handler(message.topic, bytes(message.payload), message.retain)
        else:
            self._events.put((MESSAGE, (message.topic, bytes(message.payload), message.retain)))

    def _on_subscribe(self, client, userdata, mid, reason_codes, properties):
        failed = [code for code in reason_codes if code.is_failure]
        self._events.put((SUBSCRIBED, _reason(failed[0]) if failed else None))

    def start(self):
        """Start connecting (and reconnecting) on a thread of its own."""
        self._thread = threading.Thread(target=self._run, name='mqtt', daemon=True)
        self._thread.start()

    def _run(self):
        delay = self.reconnect[0]
        first = True
        while not self._stop.is_set():
            try:
                if first:
                    self.client.connect(self.host, self.port, self.keepalive)
                else:
                    self.client.reconnect()
                first = False
            except (OSError, ssl.SSLError, ValueError) as error:
                self.last_failure = f'cannot connect to {self.host}:{self.port}: {error}'
                self._events.put((FAILED, self.last_failure))
            else:
                code = paho.MQTT_ERR_SUCCESS
                while not self._stop.is_set() and code == paho.MQTT_ERR_SUCCESS:
                    try:
                        code = self.client.loop(timeout=0.2)
                    except Exception as error:  # the handler's, whatever it raised
                        # The message it failed on is not acknowledged: the broker keeps it.
                        self.fatal = f'message handler failed: {error}'
                        self._events.put((FAILED, self.fatal))
                        self._stop.set()
                        break
                    if self.connected:
                        delay = self.reconnect[0]  # a link that came up starts back-off anew
                if self.connected:
                    self.connected = False
                    self._events.put((DISCONNECTED, paho.error_string(code)))
            if self._stop.wait(delay):
                break
            delay = min(delay * 2.0, self.reconnect[1])

    def stop(self, last=None):
        """
        Publish ``last`` (``(topic, payload)``, retained) if connected, disconnect, and stop.

        A clean disconnect: the broker does not send the Last Will.
        """
        if last is not None and self.connected:
            info = self.client.publish(last[0], last[1], qos=1, retain=True)
            deadline = time.monotonic() + 2.0
            while not info.is_published() and self.connected and time.monotonic() < deadline:
                time.sleep(0.02)
        self._stop.set()
        self.client.disconnect()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def publish(self, name, payload, retain=False):
        """Publish with QoS 1; return the message id its acknowledgement will carry."""
        return self.client.publish(name, payload, qos=1, retain=retain).mid

    def events(self):
        """Return the events since the last call: ``[(kind, detail), ...]``, in order."""
        found = []
        while True:
            try:
                found.append(self._events.get_nowait())
            except queue.Empty:
                return found

    def wait_for(self, condition, timeout):
        """Collect events until ``condition(events so far)`` or ``timeout`` s; return them."""
        seen = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                seen.append(self._events.get(timeout=0.05))
            except queue.Empty:
                pass
            if condition(seen):
                break
        return seen


class Forwarder:
    """
    Sends an outbox in order over a link; removes each message the broker acknowledged.

    At most :data:`WINDOW` messages are handed to the client at once. The client sends again,
    in order, those not acknowledged when the link comes back; after a restart of the process
    every message still in the outbox is sent again (a reader drops duplicates by ``seq``).
    """

    def __init__(self, outbox, link, window=WINDOW):
        self.outbox = outbox
        self.link = link
        self.window = window
        self._inflight = {}  # mid: outbox id
        self._last_id = 0
        self.sent = 0
        self.acked = 0

    def on_ack(self, mids):
        """Take the acknowledgements (message ids) from the link's events."""
        ids = [self._inflight.pop(mid) for mid in mids if mid in self._inflight]
        self.outbox.remove(ids)
        self.acked += len(ids)

    def pump(self):
        """Hand the client what the window allows, oldest first (while connected)."""
        if not self.link.connected:
            return
        room = self.window - len(self._inflight)
        if room <= 0:
            return
        for row_id, _, name, payload, retain in self.outbox.pending(room, self._last_id):
            self._inflight[self.link.publish(name, payload, retain)] = row_id
            self._last_id = row_id
            self.sent += 1

    @property
    def inflight(self):
        """Return how many messages wait for their acknowledgement."""
        return len(self._inflight)
