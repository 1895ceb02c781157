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
A fleet ashore, measured: how many buoys one broker and one ``shore log`` take, and the bytes.

    .venv/bin/python benchmarks/fleet.py [--seconds 20] [--fleets 100,1000,3000,10000]

Synthetic buoys (no ROS: the telemetry summary shore_link sends, at the default
``telemetry_period``, QoS 1 over TLS, spread over a few connections of a simulator account)
report to one real Mosquitto on 127.0.0.1 while one ``python -m tether_mpc.tools.shore log``
process writes them to disk. Each fleet size runs for ``--seconds``; it passes when every
message of every buoy is in the log files (no sequence number missing) within ``DRAIN`` s of
the last one sent, and it keeps up in real time when that took at most one telemetry period.
The sizes stop at the first that loses a message, or when the synthetic publishers themselves
fall behind their schedule (then the figure is a lower bound). Last, the bytes per buoy per
day of the default telemetry while casting.
"""

import argparse
import math
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import paho.mqtt.client as paho  # noqa: E402
from tether_mpc.core.node_settings import MqttSettings  # noqa: E402
from tether_mpc.core.node_settings import ShoreLinkSettings  # noqa: E402
from tether_mpc.core.shore_protocol import encode  # noqa: E402
from tether_mpc.core.shore_protocol import missing  # noqa: E402
from tether_mpc.core.shore_protocol import telemetry  # noqa: E402
from tether_mpc.core.shore_protocol import topic  # noqa: E402
from tether_mpc.io.mqtt import read_secret  # noqa: E402
from tether_mpc.tools.broker import Broker  # noqa: E402
from tether_mpc.tools.shore import read_log  # noqa: E402

PERIOD = ShoreLinkSettings().telemetry_period  # s, the default
CONNECTIONS = 8
DRAIN = 30.0  # s the log may take after the last message sent
LATE = 2.0  # s behind schedule: the publishers, not the broker, are the limit
DAY = 86400.0
# Per message on the wire, beyond MQTT: a TLS 1.2 AES-GCM record (5 header + 8 nonce + 16 tag)
# and the TCP/IPv4 headers (40), for the PUBLISH and for its PUBACK.
TLS_RECORD = 29
TCP_IP = 40


def casting_summary(seq, now):
    """Return the telemetry of a buoy in mid-cast: every field filled, the longest it gets."""
    return telemetry(seq, now, 7.123 + random.random(), 7.5 - random.random(),
                     {'state': 'moving', 'plan': 12, 'segment': 3, 'segments': 5},
                     {'state': 'ok', 'latched': False},
                     {'state': 'running', 'command_hz': -1234.5}, dropped=0)


class Publisher(threading.Thread):
    """One connection publishing the telemetry of ``buoys`` on their schedule."""

    def __init__(self, broker, user, buoys, seconds, start):
        super().__init__(daemon=True)
        self.client = paho.Client(paho.CallbackAPIVersion.VERSION2,
                                  client_id=f'synth-{buoys[0]}')
        self.client.tls_set(ca_certs=broker.ca)
        self.client.username_pw_set(user, read_secret(broker.secret(user)))
        self.client.max_inflight_messages_set(1000)
        self.acked = 0
        self.client.on_publish = self._acked
        self.client.connect('127.0.0.1', broker.port, 30)
        self.client.loop_start()
        count = max(int(seconds / PERIOD), 1)
        self.schedule = sorted((start + random.uniform(0.0, PERIOD) + k * PERIOD, buoy, k + 1)
                               for buoy in buoys for k in range(count))
        self.late = 0.0
        self.sent = 0

    def _acked(self, client, userdata, mid, reason, properties):
        self.acked += 1

    def run(self):
        for when, buoy, seq in self.schedule:
            delay = when - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self.late = max(self.late, -delay)
            self.client.publish(topic(buoy, 'telemetry'),
                                encode(casting_summary(seq, time.time())), qos=1)
            self.sent += 1

    def close(self):
        self.client.disconnect()
        self.client.loop_stop()


def lines(log_dir, step):
    """Return how many messages the log has written for the buoys of ``step``."""
    return sum(path.read_bytes().count(b'\n') for path in log_dir.glob(f's{step}-*/*.jsonl'))


def run_fleet(broker, log_dir, size, seconds, step):
    """Run ``size`` synthetic buoys for ``seconds``; return the figures of the step."""
    buoys = [f's{step}-{i}' for i in range(size)]
    start = time.monotonic() + 2.0
    publishers = [Publisher(broker, 'synth', buoys[i::CONNECTIONS], seconds, start)
                  for i in range(min(CONNECTIONS, size))]
    for publisher in publishers:
        publisher.start()
    for publisher in publishers:
        publisher.join()
    sent = sum(p.sent for p in publishers)
    done = time.monotonic()
    # Counted cheaply (lines) while the log catches up; read and checked once, at the end.
    while time.monotonic() - done < DRAIN and lines(log_dir, step) < sent:
        time.sleep(0.5)
    drained = time.monotonic() - done
    for publisher in publishers:
        publisher.close()
    logged = {buoy: rows for buoy, rows in read_log(log_dir).items()
              if buoy.startswith(f's{step}-')}
    expected = max(int(seconds / PERIOD), 1)
    lost = sum(expected - len({m['seq'] for m in logged.get(buoy, [])}) for buoy in buoys)
    gaps = sum(len(missing([m['seq'] for m in rows])) for rows in logged.values())
    return {'buoys': size, 'rate_per_s': size / PERIOD, 'sent': sent,
            'log_rate': sum(len(rows) for rows in logged.values()) / (seconds + drained),
            'logged': sum(len(rows) for rows in logged.values()), 'lost': lost, 'gaps': gaps,
            'drain_s': drained, 'late_s': max(p.late for p in publishers)}


def bytes_per_day():
    """Return ``(mqtt bytes, on-the-wire estimate)`` per buoy per day of default telemetry."""
    name = topic('buoy-0042', 'telemetry')
    samples = [len(encode(casting_summary(10 ** 6 + i, 1.8e9 + i))) for i in range(200)]
    payload = sum(samples) / len(samples)
    # PUBLISH: fixed header (1 + 2 length bytes), topic (2 + length), packet id (2); PUBACK: 4.
    mqtt = 3 + 2 + len(name) + 2 + payload + 4
    keepalive = MqttSettings().mqtt_keepalive
    pings = DAY / keepalive * (2 + 2)  # PINGREQ and PINGRESP
    per_day = DAY / PERIOD
    wire = per_day * (mqtt + 2 * (TLS_RECORD + TCP_IP)) + DAY / keepalive * 2 * (
        2 + TLS_RECORD + TCP_IP)
    return payload, per_day * mqtt + pings, wire


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--fleets', default='100,1000,3000,10000,20000')
    args = parser.parse_args(argv)
    sizes = [int(size) for size in args.fleets.split(',')]
    folder = Path(tempfile.mkdtemp(prefix='tether-fleet-'))
    broker = Broker(folder / 'broker', readers=('shore',), simulators=('synth',)).start()
    log_dir = folder / 'log'
    log = subprocess.Popen([sys.executable, '-m', 'tether_mpc.tools.shore', '--port',
                            str(broker.port), '--ca', broker.ca, '--user', 'shore',
                            '--password-file', broker.secret('shore'), 'log', str(log_dir)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    print(f'default telemetry_period {PERIOD:g} s; {CONNECTIONS} publisher connections; '
          f'{args.seconds:g} s per fleet size; one broker, one log process (this machine)')
    print('| buoys | messages/s | sent | logged | not logged | gaps | log drained in s | '
          'log messages/s | publishers late s |')
    print('|---|---|---|---|---|---|---|---|---|')
    best = 0
    real_time = 0
    limited = False
    try:
        for step, size in enumerate(sizes):
            row = run_fleet(broker, log_dir, size, args.seconds, step)
            print(f'| {row["buoys"]} | {row["rate_per_s"]:g} | {row["sent"]} | {row["logged"]} '
                  f'| {row["lost"]} | {row["gaps"]} | {row["drain_s"]:.1f} | '
                  f'{row["log_rate"]:.0f} | {row["late_s"]:.2f} |', flush=True)
            if row['lost'] or row['gaps']:
                break
            best = size
            if row['drain_s'] <= PERIOD:
                real_time = size
            if row['late_s'] > LATE:
                limited = True
                break
    finally:
        log.send_signal(signal.SIGINT)
        log.wait(timeout=30)
        broker.stop()
    bound = ' (at least: the synthetic publishers fell behind first)' if limited else ''
    print(f'\nlargest fleet with no message lost: {best} buoys{bound}; the log kept up in real '
          f'time (drained within one telemetry period) up to {real_time} buoys')
    payload, mqtt, wire = bytes_per_day()
    print(f'telemetry while casting: {payload:.0f} bytes of JSON per message, one every '
          f'{PERIOD:g} s: {mqtt / 1e6:.2f} MB per buoy per day of MQTT (with PUBACKs and '
          f'keep-alives), about {wire / 1e6:.2f} MB on the wire with TLS and TCP/IP headers')
    print(f'(the outbox holds {ShoreLinkSettings().outbox_capacity} messages: '
          f'{ShoreLinkSettings().outbox_capacity * PERIOD / DAY:.1f} days of outage)')
    return 0 if math.isfinite(payload) else 1


if __name__ == '__main__':
    raise SystemExit(main())
