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
The broker's security and the outbox's delivery, against a real Mosquitto (no ROS).

Mosquitto runs on 127.0.0.1 on a free port with the configuration tools/broker.py makes: TLS
only, a password per account, an ACL. The link's outage here lasts a few seconds; a 60 s one
takes the same code path (the link's reconnect loop, the outbox left as it was).
"""

import json
import os
import ssl
import subprocess
import sys

import paho.mqtt.client as paho
import pytest
from tether_mpc.core.shore_protocol import missing
from tether_mpc.io.mqtt import CONNECTED
from tether_mpc.io.mqtt import FAILED
from tether_mpc.io.mqtt import Forwarder
from tether_mpc.io.mqtt import MESSAGE
from tether_mpc.io.mqtt import MqttLink
from tether_mpc.io.mqtt import read_secret
from tether_mpc.io.mqtt import SUBSCRIBED
from tether_mpc.io.outbox import Outbox
from tether_mpc.tools.broker import Broker
from tether_mpc.tools.broker import make_ca
from tether_mpc.tools.shore import LogWriter
from tether_mpc.tools.shore import read_log

HOST = '127.0.0.1'


@pytest.fixture(scope='module')
def broker(tmp_path_factory):
    started = Broker(tmp_path_factory.mktemp('broker'), buoys=('b1', 'b2'),
                     operators=('operator',), readers=('shore',)).start()
    yield started
    started.stop()


def link(broker, user, subscriptions=(), password=None, ca=None, client_id=None, **kwargs):
    made = MqttLink(client_id or f'test-{user}-{os.urandom(3).hex()}', HOST, broker.port,
                    ca or broker.ca, user, password or read_secret(broker.secret(user)),
                    keepalive=10.0, reconnect=(0.1, 0.5), subscriptions=subscriptions, **kwargs)
    made.start()
    return made


def outcome(made, subscriptions=0):
    """Return ``(connected, failure)`` once the link connected (and subscribed) or failed."""
    events = made.wait_for(lambda seen: any(kind == FAILED for kind, _ in seen) or (
        any(kind == CONNECTED for kind, _ in seen)
        and sum(kind == SUBSCRIBED for kind, _ in seen) >= subscriptions), 10.0)
    failures = [detail for kind, detail in events if kind == FAILED]
    return made.connected and not failures, failures[0] if failures else None


def received(made, until, timeout=10.0):
    """Return the ``(topic, payload)`` received until one on topic ``until`` came."""
    events = made.wait_for(lambda seen: any(kind == MESSAGE and detail[0] == until
                                            for kind, detail in seen), timeout)
    return [(detail[0], detail[1]) for kind, detail in events if kind == MESSAGE]


def test_the_broker_listens_on_loopback_with_tls_only(broker):
    conf = (broker.folder / 'mosquitto.conf').read_text()
    assert f'listener {broker.port} 127.0.0.1' in conf and 'allow_anonymous false' in conf
    assert conf.count('listener ') == 1
    plain = paho.Client(paho.CallbackAPIVersion.VERSION2, client_id='plain')
    plain.username_pw_set('operator', read_secret(broker.secret('operator')))
    # Without TLS the broker never answers CONNECT: the handshake fails or the socket closes.
    codes = []
    plain.on_connect = lambda client, userdata, flags, reason, properties: codes.append(reason)
    try:
        plain.connect(HOST, broker.port, 5)
        for _ in range(50):
            if plain.loop(timeout=0.1) != paho.MQTT_ERR_SUCCESS:
                break
    except OSError:
        pass
    assert not any(not code.is_failure for code in codes)
    # No password is stored in the clear.
    assert read_secret(broker.secret('operator')) not in (broker.folder / 'passwd').read_text()


def test_anonymous_and_wrong_password_clients_are_refused(broker):
    anonymous = paho.Client(paho.CallbackAPIVersion.VERSION2, client_id='anonymous')
    anonymous.tls_set(ca_certs=broker.ca, cert_reqs=ssl.CERT_REQUIRED)
    codes = []
    anonymous.on_connect = lambda client, userdata, flags, reason, properties: codes.append(
        reason)
    anonymous.connect(HOST, broker.port, 5)
    while not codes and anonymous.loop(timeout=0.1) == paho.MQTT_ERR_SUCCESS:
        pass
    assert codes and codes[0].is_failure and 'authori' in str(codes[0]).lower()
    wrong = link(broker, 'operator', password='not-the-password')
    try:
        ok, failure = outcome(wrong)
        assert not ok and 'Not authorized' in failure
    finally:
        wrong.stop()


def test_a_broker_certificate_the_client_does_not_trust_is_refused(broker, tmp_path):
    other_ca = make_ca(tmp_path / 'other', 'somebody else')
    untrusting = link(broker, 'operator', ca=str(other_ca))
    try:
        ok, failure = outcome(untrusting)
        assert not ok and 'certificate verify failed' in failure
    finally:
        untrusting.stop()


def test_the_acl_keeps_each_buoy_to_its_own_topics_and_only_operators_command(broker):
    reader = link(broker, 'shore', ('tether/+/telemetry', 'tether/+/cmd'))
    b1 = link(broker, 'b1', ('tether/b1/cmd', 'tether/b2/cmd'))
    operator = link(broker, 'operator')
    links = [reader, b1, operator]
    try:
        assert outcome(reader, 2)[0] and outcome(b1, 2)[0] and outcome(operator)[0]
        # b1 posing as b2 is dropped; its own telemetry, sent after it, arrives.
        b1.publish('tether/b2/telemetry', b'{"forged": 1}')
        b1.publish('tether/b1/telemetry', b'{"own": 1}')
        own = [('tether/b1/telemetry', b'{"own": 1}')]
        assert received(reader, 'tether/b1/telemetry') == own
        # The read-only account cannot command; b1 never hears b2's commands.
        reader.publish('tether/b1/cmd', b'{"from": "reader"}')
        operator.publish('tether/b2/cmd', b'{"for": "b2"}')
        operator.publish('tether/b1/cmd', b'{"from": "operator"}')
        assert received(b1, 'tether/b1/cmd') == [('tether/b1/cmd', b'{"from": "operator"}')]
    finally:
        for made in links:
            made.stop()


def pump(forwarder, until, timeout=30.0):
    """Run the forwarder on its link's events until ``until()``; return whether it came."""
    def step(seen):
        forwarder.on_ack([detail for kind, detail in seen if kind == 'ack'])
        seen.clear()
        forwarder.pump()
        return until()
    forwarder.link.wait_for(step, timeout)
    return until()


def test_the_outbox_loses_nothing_across_a_broker_restart_and_an_outage(broker, tmp_path):
    writer = LogWriter(tmp_path / 'log')
    logger = link(broker, 'shore', ('tether/+/telemetry',), clean=False, handler=writer.take)
    box = Outbox(tmp_path / 'outbox.sqlite3', capacity=1000)
    buoy = link(broker, 'b1')
    forwarder = Forwarder(box, buoy)

    def put(count):
        for _ in range(count):
            box.append('tether/b1/telemetry', lambda seq, dropped: json.dumps(
                {'seq': seq, 't': 1.8e9 + seq}).encode())

    try:
        assert outcome(logger, 1)[0]
        put(30)
        assert pump(forwarder, lambda: len(box) == 0)
        broker.restart()  # in flight or not, nothing acknowledged is lost
        put(30)
        assert pump(forwarder, lambda: len(box) == 0)
        broker.stop()  # an outage: the buoy keeps writing to its outbox
        put(30)
        assert not buoy.connected and len(box) == 30
        broker.start()
        assert pump(forwarder, lambda: len(box) == 0)
        logger.wait_for(lambda seen: writer.counts['written'] >= 90, 20.0)
    finally:
        buoy.stop()
        logger.stop()
        writer.close()
        if broker.process.poll() is not None:
            broker.start()
    logged = [m['seq'] for m in read_log(tmp_path / 'log')['b1']]
    assert logged == list(range(1, 91)) and not missing(logged)


def shore(broker, user, *args):
    return subprocess.run([sys.executable, '-m', 'tether_mpc.tools.shore', '--host', HOST,
                           '--port', str(broker.port), '--ca', broker.ca, '--user', user,
                           '--password-file', broker.secret(user), *args],
                          capture_output=True, text=True, timeout=60)


def test_the_shore_tool_says_why_it_cannot_connect_or_got_no_reply(broker, tmp_path):
    wrong = tmp_path / 'wrong'
    wrong.write_text('not-it\n')
    refused = subprocess.run([sys.executable, '-m', 'tether_mpc.tools.shore', '--port',
                              str(broker.port), '--ca', broker.ca, '--user', 'operator',
                              '--password-file', str(wrong), 'fleet'],
                             capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and 'Not authorized' in refused.stderr
    assert 'not-it' not in refused.stderr + refused.stdout
    # Nobody answers for b2 (and the read-only account may not command anyway).
    silent = shore(broker, 'shore', 'send', 'b2', '--tare', '--timeout', '1')
    assert silent.returncode == 1 and 'no reply from b2 in 1 s' in silent.stderr


def test_a_message_the_log_could_not_write_stays_queued_at_the_broker(broker, tmp_path):
    def full_disk(name, payload, retained):
        raise OSError(28, 'No space left on device')

    failing = link(broker, 'shore', ('tether/b2/telemetry',), clean=False, handler=full_disk,
                   client_id='test-log-queued')
    b2 = link(broker, 'b2')
    try:
        assert outcome(failing, 1)[0] and outcome(b2)[0]
        b2.publish('tether/b2/telemetry', json.dumps({'seq': 1, 't': 1.8e9}).encode())
        failing.wait_for(lambda seen: failing.fatal is not None, 10.0)
        assert 'No space left' in failing.fatal
    finally:
        failing.stop()
    writer = LogWriter(tmp_path / 'log')
    again = link(broker, 'shore', ('tether/b2/telemetry',), clean=False, handler=writer.take,
                 client_id='test-log-queued')
    try:
        again.wait_for(lambda seen: writer.counts['written'] >= 1, 10.0)
    finally:
        again.stop()
        b2.stop()
        writer.close()
    assert [m['seq'] for m in read_log(tmp_path / 'log')['b2']] == [1]


def test_fleet_and_watch_show_what_the_buoys_report(broker):
    b1 = link(broker, 'b1')
    try:
        assert outcome(b1)[0]
        infos = [b1.client.publish('tether/b1/status', b'{"state":"online","t":1.8e9}', qos=1,
                                   retain=True),
                 b1.client.publish('tether/b1/telemetry', json.dumps(
                     {'seq': 3, 't': 1.8e9, 'depth': 2.5, 'cast': 'holding'}).encode(), qos=1,
                     retain=True)]
        for info in infos:
            info.wait_for_publish(10.0)
        fleet = shore(broker, 'shore', 'fleet', '--json', '--wait', '0.5')
        assert fleet.returncode == 0, fleet.stderr
        row = json.loads(fleet.stdout)['b1']
        assert (row['link'], row['depth'], row['cast'], row['seq']) == ('online', 2.5,
                                                                        'holding', 3)
        table = shore(broker, 'shore', 'fleet', '--wait', '0.5')
        assert 'b1' in table.stdout and 'online' in table.stdout
        watched = shore(broker, 'operator', 'watch', 'b1', '--count', '2', '--duration', '10')
        assert watched.returncode == 0
        assert sorted(line.split()[0] for line in watched.stdout.splitlines()) == [
            'status', 'telemetry']
    finally:
        for name in ('status', 'telemetry'):  # leave no retained message for other tests
            b1.client.publish(f'tether/b1/{name}', b'', qos=1, retain=True).wait_for_publish(5)
        b1.stop()
