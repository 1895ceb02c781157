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
The shore tool: see the fleet, watch a buoy, command one, and log them all (MQTT, no ROS).

Usage::

    python -m tether_mpc.tools.shore CONNECTION fleet [--wait S] [--json]
    python -m tether_mpc.tools.shore CONNECTION watch BUOY [--count N] [--duration S]
    python -m tether_mpc.tools.shore CONNECTION send BUOY --depth M | --cast FILE | --stop
        | --release | --tare [--timeout S]
    python -m tether_mpc.tools.shore CONNECTION log DIR [--duration S]
    python -m tether_mpc.tools.shore CONNECTION serve [--log DIR] [--listen ADDRESS]
        [--web-port P] [--cert FILE --key FILE] [--allow NAMES] [--hours H]
        [--stale-after S]
    python -m tether_mpc.tools.shore gaps DIR

CONNECTION is ``--host H --port P --ca CA.crt --user NAME --password-file FILE`` (or the
environment: TETHER_MQTT_HOST, _PORT, _CA, _USER, _PASSWORD_FILE); TLS only, and the
password is read from its file, never from the command line. ``send`` waits for the buoy's
reply: exit 0 when the command was taken, 1 when refused (the reason on stderr) or when no
reply came in ``--timeout``. ``log`` writes every buoy's telemetry, events and replies to
``DIR/<buoy>/<YYYY-MM-DD>.jsonl`` (UTC day of the message), one JSON object a line,
deduplicated by sequence number; ``gaps`` lists what is missing. ``serve`` is the fleet page
(tools/fleet_page.py): every buoy live in a browser, read-only, behind a login checked by the
broker; on 127.0.0.1 unless ``--listen`` says otherwise, and then only over TLS (``--cert``,
``--key``). Exit status 2 for bad arguments or a connection that cannot be made.
"""

import argparse
import asyncio
import datetime
import json
import os
from pathlib import Path
import signal
import ssl
import sys
import threading
import time

from ..core.shore_protocol import CAST
from ..core.shore_protocol import check_name
from ..core.shore_protocol import CMD
from ..core.shore_protocol import command_payload
from ..core.shore_protocol import DEPTH
from ..core.shore_protocol import FORWARDED
from ..core.shore_protocol import missing
from ..core.shore_protocol import parse_topic
from ..core.shore_protocol import RELEASE
from ..core.shore_protocol import REPLY
from ..core.shore_protocol import ROOT
from ..core.shore_protocol import STATUS
from ..core.shore_protocol import STOP
from ..core.shore_protocol import TARE
from ..core.shore_protocol import TELEMETRY
from ..core.shore_protocol import topic
from ..core.trajectory import CastPlanError
from ..io.mqtt import CONNECTED
from ..io.mqtt import FAILED
from ..io.mqtt import LinkError
from ..io.mqtt import MESSAGE
from ..io.mqtt import MqttLink
from ..io.mqtt import read_secret
from ..io.mqtt import SUBSCRIBED
from ..io.params import load_cast

ENV = 'TETHER_MQTT_'
CONNECT_TIMEOUT = 10.0  # s
# Log files kept open at once (a fleet has a file per buoy and day; the system limits them).
MAX_OPEN_FILES = 256


def _connection(parser):
    group = parser.add_argument_group('connection (TLS only)')
    group.add_argument('--host', default=os.environ.get(ENV + 'HOST', '127.0.0.1'),
                       help='broker host (default $TETHER_MQTT_HOST or 127.0.0.1)')
    group.add_argument('--port', type=int, default=int(os.environ.get(ENV + 'PORT', 8883)),
                       help='broker TLS port (default $TETHER_MQTT_PORT or 8883)')
    group.add_argument('--ca', default=os.environ.get(ENV + 'CA'),
                       help='CA certificate the broker must be signed by ($TETHER_MQTT_CA)')
    group.add_argument('--user', default=os.environ.get(ENV + 'USER'),
                       help='account; also the sender of commands ($TETHER_MQTT_USER)')
    group.add_argument('--password-file', default=os.environ.get(ENV + 'PASSWORD_FILE'),
                       help="file holding the account's password ($TETHER_MQTT_PASSWORD_FILE)")


def _parser():
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.shore',
                                     description=__doc__.strip().splitlines()[0])
    _connection(parser)
    sub = parser.add_subparsers(dest='action', required=True)
    fleet = sub.add_parser('fleet', help='every buoy: link, last seen, state, depth')
    fleet.add_argument('--wait', type=float, default=2.0,
                       help='seconds to collect the retained status and telemetry (default 2)')
    fleet.add_argument('--json', action='store_true', help='print one JSON object')
    watch = sub.add_parser('watch', help="print a buoy's messages as they come")
    watch.add_argument('buoy')
    watch.add_argument('--count', type=int, default=0, help='stop after N messages')
    watch.add_argument('--duration', type=float, default=0.0, help='stop after S seconds')
    send = sub.add_parser('send', help='send one command and wait for its reply')
    send.add_argument('buoy')
    what = send.add_mutually_exclusive_group(required=True)
    what.add_argument('--depth', type=float, help='target depth, m (positive down)')
    what.add_argument('--cast', help='cast plan YAML file (sent inline)')
    what.add_argument('--stop', action='store_true', help='operator stop (latched)')
    what.add_argument('--release', action='store_true', help='release the latched holds')
    what.add_argument('--tare', action='store_true', help='tare the depth sensor')
    send.add_argument('--timeout', type=float, default=20.0,
                      help='seconds to wait for the reply (default 20)')
    send.add_argument('--seq', type=int, default=None,
                      help='sequence number (default: UTC microseconds, always increasing)')
    log = sub.add_parser('log', help='log every buoy to DIR/<buoy>/<day>.jsonl')
    log.add_argument('dir')
    log.add_argument('--duration', type=float, default=0.0, help='stop after S seconds')
    log.add_argument('--client-id', default=None,
                     help='MQTT client id of the log (its queue at the broker while away; '
                     'default tether-log-<user>)')
    serve = sub.add_parser('serve', help='the fleet page: every buoy live in a browser')
    serve.add_argument('--log', default=None,
                       help="the shore log's folder: the hours before the page started and "
                       "the day's holds")
    serve.add_argument('--listen', default='127.0.0.1',
                       help='address the page listens on (default 127.0.0.1; any other '
                       'needs --cert and --key)')
    serve.add_argument('--web-port', type=int, default=8443, help='its port (default 8443)')
    serve.add_argument('--cert', default=None,
                       help='TLS certificate of the page (PEM; e.g. signed by the CA that '
                       'tools/broker.py makes)')
    serve.add_argument('--key', default=None, help="the certificate's private key (PEM)")
    serve.add_argument('--allow', default=None,
                       help='accounts that may log in, comma separated: operators and readers '
                       "(default: the page's own --user); the broker checks the password")
    serve.add_argument('--hours', type=float, default=3.0,
                       help='hours of depth and setpoint kept and plotted (default 3)')
    serve.add_argument('--stale-after', type=float, default=30.0,
                       help='a buoy silent this many seconds is stale (default 30)')
    serve.add_argument('--duration', type=float, default=0.0, help='stop after S seconds')
    gaps = sub.add_parser('gaps', help='list what is missing in a log folder (no broker)')
    gaps.add_argument('dir')
    return parser


def _link(options, client_id, subscriptions, clean=True, handler=None):
    """
    Return a started link, connected and subscribed, and the messages that came meanwhile.

    Raises LinkError if it cannot be made (refused, untrusted certificate, no broker).
    """
    for name in ('ca', 'user', 'password_file'):
        if not getattr(options, name):
            raise LinkError(f'--{name.replace("_", "-")} is required (or $TETHER_MQTT_'
                            f'{name.upper()})')
    link = MqttLink(client_id, options.host, options.port, options.ca, options.user,
                    read_secret(options.password_file), keepalive=30.0, reconnect=(0.5, 10.0),
                    subscriptions=subscriptions, clean=clean, handler=handler)
    link.start()
    seen = link.wait_for(lambda events: any(kind == FAILED for kind, _ in events) or sum(
        kind == SUBSCRIBED for kind, _ in events) >= len(subscriptions) and any(
        kind == CONNECTED for kind, _ in events), CONNECT_TIMEOUT)
    failed = [detail for kind, detail in seen if kind == FAILED]
    refused = [detail for kind, detail in seen if kind == SUBSCRIBED and detail]
    if failed or refused or not link.connected:
        link.stop()
        raise LinkError(failed[0] if failed else f'subscription refused: {refused[0]}'
                        if refused else f'no connection to {options.host}:{options.port} in '
                        f'{CONNECT_TIMEOUT:g} s')
    # Messages that came with the subscriptions (retained ones) are the caller's.
    return link, [detail for kind, detail in seen if kind == MESSAGE]


def _messages(link, seconds, early=()):
    """Yield ``(topic, payload, retained)``: ``early``, then those received for ``seconds``."""
    yield from early
    deadline = time.monotonic() + seconds if seconds else None
    while deadline is None or time.monotonic() < deadline:
        for kind, detail in link.wait_for(lambda events: bool(events), 0.2):
            if kind == MESSAGE:
                yield detail


def _json(payload):
    try:
        value = json.loads(payload)
    except (ValueError, RecursionError):
        return None
    return value if isinstance(value, dict) else None


def fleet(options):
    """Print every buoy the broker holds a status or telemetry of."""
    link, early = _link(options, f'tether-fleet-{options.user}-{os.getpid()}',
                        (f'{ROOT}/+/{STATUS}', f'{ROOT}/+/{TELEMETRY}'))
    buoys = {}
    try:
        for name, payload, _ in _messages(link, options.wait, early):
            try:
                buoy, kind = parse_topic(name)
            except ValueError:
                continue
            message = _json(payload)
            if message is not None:
                buoys.setdefault(buoy, {})[kind] = message
    finally:
        link.stop()
    now = time.time()
    rows = {}
    for buoy, kinds in sorted(buoys.items()):
        data = kinds.get(TELEMETRY, {})
        status = kinds.get(STATUS, {})
        seen = data.get('t')
        rows[buoy] = {'link': status.get('state', '?'),
                      'last_seen_s': round(now - seen, 1) if isinstance(seen, (int, float))
                      else None, 'cast': data.get('cast'), 'depth': data.get('depth'),
                      'setpoint': data.get('sp'), 'safety': data.get('safety'),
                      'seq': data.get('seq')}
    if options.json:
        print(json.dumps(rows, sort_keys=True))
        return 0
    print(f'{"buoy":<16} {"link":<8} {"seen s ago":>10} {"cast":<9} {"depth m":>8} '
          f'{"setpoint":>8}  safety')
    for buoy, row in rows.items():
        print(f'{buoy:<16} {row["link"]:<8} {_text(row["last_seen_s"]):>10} '
              f'{_text(row["cast"]):<9} {_text(row["depth"]):>8} {_text(row["setpoint"]):>8}  '
              f'{_text(row["safety"])}')
    if not rows:
        print('(no buoy has reported to this broker)')
    return 0


def _text(value):
    return '-' if value is None else str(value)


def watch(options):
    """Print each message of one buoy, one line each: topic kind, then the JSON."""
    check_name(options.buoy)
    link, early = _link(options, f'tether-watch-{options.user}-{os.getpid()}',
                        (f'{ROOT}/{options.buoy}/#',))
    count = 0
    try:
        for name, payload, retained in _messages(link, options.duration, early):
            kind = name.rsplit('/', 1)[-1]
            text = payload.decode('utf-8', 'replace')
            print(f'{kind}{" (retained)" if retained else ""} {text}', flush=True)
            count += 1
            if options.count and count >= options.count:
                break
    finally:
        link.stop()
    return 0


def _command(options):
    """Return ``(command name, its fields)``; raise CastPlanError for a bad plan file."""
    if options.depth is not None:
        return DEPTH, {DEPTH: options.depth}
    if options.cast:
        return CAST, {'plan': load_cast(options.cast)}
    return (STOP, {}) if options.stop else (RELEASE, {}) if options.release else (TARE, {})


def send(options):
    """Send one command to a buoy and wait for its reply; return the exit status."""
    check_name(options.buoy)
    check_name(options.user, 'sender')
    try:
        name, fields = _command(options)
    except CastPlanError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    seq = options.seq if options.seq is not None else time.time_ns() // 1000
    link, early = _link(options, f'tether-send-{options.user}-{os.getpid()}',
                        (topic(options.buoy, REPLY),))
    try:
        link.publish(topic(options.buoy, CMD),
                     command_payload(options.user, seq, time.time(), name, **fields))
        print(f'sent {name} to {options.buoy} as {options.user}, seq {seq}', flush=True)
        for _, payload, _ in _messages(link, options.timeout, early):
            answer = _json(payload)
            if answer and answer.get('sender') == options.user and answer.get('cmd_seq') == seq:
                print(json.dumps(answer, sort_keys=True), flush=True)
                if answer.get('accepted'):
                    return 0
                print(f'error: {options.buoy} refused {name}: {answer.get("reason", "")}',
                      file=sys.stderr)
                return 1
    finally:
        link.stop()
    print(f'error: no reply from {options.buoy} in {options.timeout:g} s (is it online? see '
          '`fleet`; an account that may not command gets no reply)', file=sys.stderr)
    return 1


class LogWriter:
    """
    Writes each buoy's messages to ``DIR/<buoy>/<YYYY-MM-DD>.jsonl``, each ``seq`` once.

    The sequence numbers already in the folder are read first, so a restarted log writes no
    duplicate either. :meth:`take` runs before the broker is acknowledged: a message is in
    its file (flushed to the system) before the broker forgets it.
    """

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.seen = {buoy: {m['seq'] for m in messages}
                     for buoy, messages in read_log(self.folder).items()}
        self.counts = {'written': 0, 'duplicates': 0, 'malformed': 0}
        self._files = {}
        self._lock = threading.Lock()

    def take(self, name, payload, retained=False):
        """Write one received message (or count it as a duplicate or malformed)."""
        with self._lock:
            try:
                buoy, kind = parse_topic(name)
            except ValueError:
                self.counts['malformed'] += 1
                return
            message = _json(payload)
            if kind not in FORWARDED or message is None or not isinstance(
                    message.get('seq'), int) or not isinstance(message.get('t'), (int, float)):
                self.counts['malformed'] += kind in FORWARDED
                return
            seen = self.seen.setdefault(buoy, set())
            if message['seq'] in seen:
                self.counts['duplicates'] += 1
                return
            try:
                day = datetime.datetime.fromtimestamp(message['t'], datetime.timezone.utc)
            except (OverflowError, OSError, ValueError):
                self.counts['malformed'] += 1
                return
            key = (buoy, day.strftime('%Y-%m-%d'))
            stream = self._files.pop(key, None)
            if stream is None:
                if len(self._files) >= MAX_OPEN_FILES:
                    self._files.pop(next(iter(self._files))).close()  # the least recent
                (self.folder / buoy).mkdir(exist_ok=True)
                stream = open(self.folder / buoy / f'{key[1]}.jsonl', 'a', encoding='utf-8')
            self._files[key] = stream  # now the most recent
            stream.write(json.dumps({'kind': kind, **message}, separators=(',', ':')) + '\n')
            stream.flush()
            seen.add(message['seq'])
            self.counts['written'] += 1

    def close(self):
        with self._lock:
            for stream in self._files.values():
                stream.close()
            self._files.clear()


def read_log(folder):
    """Return ``{buoy: [message, ...]}`` of a log folder, each buoy's sorted by ``seq``."""
    found = {}
    for path in sorted(Path(folder).glob('*/*.jsonl')):
        rows = found.setdefault(path.parent.name, [])
        with open(path, encoding='utf-8') as stream:
            for line in stream:
                message = _json(line)
                if message is not None and isinstance(message.get('seq'), int):
                    rows.append(message)
    return {buoy: sorted(rows, key=lambda m: m['seq']) for buoy, rows in found.items()}


def _stop_on_term(signum, frame):
    raise KeyboardInterrupt


def log(options):
    """Log every buoy until Ctrl-C, SIGTERM or ``--duration``; print what was written."""
    writer = LogWriter(options.dir)
    client_id = options.client_id or f'tether-log-{options.user}'
    # A persistent session: while the log is away, the broker keeps its messages (QoS 1).
    link, _ = _link(options, client_id, tuple(f'{ROOT}/+/{kind}' for kind in FORWARDED),
                    clean=False, handler=writer.take)
    signal.signal(signal.SIGTERM, _stop_on_term)
    print(f'logging to {options.dir} as {client_id}', flush=True)
    try:
        end = time.monotonic() + options.duration if options.duration else None
        while (end is None or time.monotonic() < end) and link.fatal is None:
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    finally:
        link.stop()
        writer.close()
    print(json.dumps(writer.counts, sort_keys=True), flush=True)
    if link.fatal is not None:
        # A message that could not be written is still queued at the broker for this log.
        print(f'error: {link.fatal}', file=sys.stderr)
        return 1
    return 0


def serve(options):
    """Serve the fleet page until Ctrl-C, SIGTERM or ``--duration``."""
    from . import fleet_page  # aiohttp and plotly: only for this action
    if not 0.0 < options.hours <= 48.0:
        raise ValueError('--hours: expected more than 0 and at most 48')
    if not 1.0 <= options.stale_after <= 3600.0:
        raise ValueError('--stale-after: expected 1 to 3600 s')
    if (options.cert is None) != (options.key is None):
        raise ValueError('--cert and --key go together')
    if options.cert is None and not fleet_page.is_loopback(options.listen):
        raise ValueError(f'listening on {options.listen} (not loopback) needs TLS: give --cert '
                         'and --key')
    context = None
    if options.cert is not None:
        context = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
        try:
            context.load_cert_chain(options.cert, options.key)
        except (OSError, ssl.SSLError) as error:
            raise ValueError(f'cannot use --cert/--key: {error}') from None
    fleet = fleet_page.Fleet(history_s=options.hours * 3600.0,
                             stale_after=options.stale_after)
    if options.log:
        print(f'{fleet.load_log(options.log)} message(s) from the log {options.log}',
              flush=True)
    allowed = [check_name(name, 'account') for name in (options.allow or options.user or '')
               .replace(' ', ',').split(',') if name]
    login = fleet_page.BrokerLogin(options.host, options.port, options.ca, allowed)
    app = fleet_page.make_app(fleet, login, tls=context is not None)
    return asyncio.run(_serve(options, app, context))


async def _serve(options, app, context):
    from aiohttp import web
    from .fleet_page import feed
    loop = asyncio.get_running_loop()
    link, _ = _link(options, f'tether-serve-{options.user}-{os.getpid()}',
                    tuple(f'{ROOT}/+/{kind}' for kind in FORWARDED + (STATUS,)),
                    handler=feed(app, loop))
    runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=2.0)
    try:
        await runner.setup()
        site = web.TCPSite(runner, options.listen, options.web_port, ssl_context=context)
        try:
            await site.start()
        except OSError as error:
            raise LinkError(f'cannot listen on {options.listen}:{options.web_port}: '
                            f'{error}') from None
        scheme = 'https' if context is not None else 'http'
        print(f'fleet page on {scheme}://{options.listen}:{options.web_port}/ (Ctrl-C stops it)',
              flush=True)
        stop = asyncio.Event()
        for number in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(number, stop.set)
        try:
            await asyncio.wait_for(stop.wait(), options.duration or None)
        except asyncio.TimeoutError:
            pass
    finally:
        link.stop()
        await runner.cleanup()
    return 0


def gaps(options):
    """Print, per buoy, the sequence numbers logged and the ranges missing."""
    found = read_log(options.dir)
    for buoy, messages in sorted(found.items()):
        seqs = [m['seq'] for m in messages]
        holes = missing(seqs)
        print(json.dumps({'buoy': buoy, 'first': seqs[0], 'last': seqs[-1],
                          'count': len(set(seqs)), 'missing': holes}))
    return 0


def main(argv=None):
    """Entry point of ``python -m tether_mpc.tools.shore`` (and ``shore``)."""
    options = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    actions = {'fleet': fleet, 'watch': watch, 'send': send, 'log': log, 'serve': serve,
               'gaps': gaps}
    try:
        return actions[options.action](options)
    except (LinkError, ValueError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    raise SystemExit(main())
