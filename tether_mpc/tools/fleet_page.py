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
The fleet page ashore (``shore serve``): every buoy live in a browser, read-only.

:class:`Fleet` keeps what the page shows, from the broker (the same topics ``shore log``
takes) and from the shore log folder (the hours before the page started, and the day's
holds): each buoy's link state (live, stale, offline by its Last Will, backlog still
draining), its cast, controller and safety state with the latched holds, depth and setpoint
of the last hours, and its holds with their scores. :func:`make_app` is the aiohttp
application: a login (an operator's or reader's account, checked by the broker itself: see
:class:`BrokerLogin`), a signed HttpOnly session cookie, the page, JSON snapshots and one
Server-Sent Events stream that pushes every change. plotly.js is served from the installed
``plotly`` package: nothing is fetched from elsewhere, at run time or by the browser.
"""

import asyncio
import base64
import collections
import datetime
import hashlib
import hmac
import importlib.util
import ipaddress
import json
import math
from pathlib import Path
import secrets
import threading
import time

from aiohttp import web

from ..core.shore_protocol import check_name
from ..core.shore_protocol import EVENT
from ..core.shore_protocol import FORWARDED
from ..core.shore_protocol import parse_topic
from ..core.shore_protocol import REPLY
from ..core.shore_protocol import ROOT
from ..core.shore_protocol import STATUS
from ..core.shore_protocol import TELEMETRY
from ..io.mqtt import CONNECTED
from ..io.mqtt import FAILED
from ..io.mqtt import LinkError
from ..io.mqtt import MqttLink
from ..io.mqtt import SUBSCRIBED

LIVE = 'live'
STALE = 'stale'
OFFLINE = 'offline'
BACKLOG = 'backlog'
UNKNOWN = 'unknown'
# What one buoy keeps in memory at most: points of depth and setpoint, holds, the day's holds.
MAX_POINTS = 20000
MAX_HOLDS = 20
MAX_DAY_HOLDS = 2000
MAX_BUOYS = 2000
# Longest query string and request body taken (a login form is far smaller), bytes.
MAX_QUERY = 512
MAX_BODY = 4096
# Events queued for one browser before it is dropped as too slow (it reconnects).
MAX_QUEUED = 1000
COOKIE = 'tether_session'
SESSION_S = 12 * 3600.0
LOGIN_TIMEOUT = 10.0  # s for the broker to answer a login
LOGIN_FAILURE_DELAY = 1.0  # s before a refused login is answered (guessing made slow)
MAX_LOGIN_CHECKS = 2  # broker connects for logins at once
TICK = 1.0  # s between pushes of every buoy's state (stale comes with time, no message)
HEARTBEAT = 15.0  # s between SSE comments that keep proxies from closing the stream


def _json(payload):
    try:
        value = json.loads(payload)
    except (ValueError, RecursionError, UnicodeDecodeError):
        return None
    return value if isinstance(value, dict) else None


def _number(value):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    return float(value) if ok and math.isfinite(value) else None


def _day(seconds):
    return datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc).strftime('%Y-%m-%d')


class _Buoy:
    """What the page knows of one buoy."""

    def __init__(self):
        self.status = None       # the last status message (online / offline)
        self.telemetry = None    # the last telemetry message
        self.received = None     # shore time the last telemetry came, s
        self.late = False        # the last telemetry came long after it was sent (a backlog)
        self.last_seq = 0        # newest seq taken into the series
        self.points = collections.deque(maxlen=MAX_POINTS)  # (t, depth, setpoint)
        self.holds = collections.deque(maxlen=MAX_HOLDS)    # hold_ended events, newest last
        self.day_holds = collections.deque(maxlen=MAX_DAY_HOLDS)
        self.hold_seqs = set()
        self.safety = None       # the last safety event
        self.reply = None        # the last reply


class Fleet:
    """
    The fleet as the page shows it; thread-safe (MQTT on its thread, the page on asyncio's).

    Parameters
    ----------
    history_s : float
        How far back depth and setpoint are kept and plotted, s.
    stale_after : float
        A buoy whose newest telemetry is older than this (by its own ``t``) is stale, s.
    backlog_after : float
        A telemetry message received this much after its ``t`` was sent from the buoy's
        outbox after an outage: the buoy is still draining its backlog, s.
    clock : callable
        UTC seconds now (tests give their own).

    """

    def __init__(self, history_s=3 * 3600.0, stale_after=30.0, backlog_after=20.0,
                 clock=time.time):
        self.history_s = float(history_s)
        self.stale_after = float(stale_after)
        self.backlog_after = float(backlog_after)
        self.clock = clock
        self.buoys = {}
        self._lock = threading.Lock()

    def load_log(self, folder):
        """Take the shore log's files of today and yesterday (UTC); return the messages taken."""
        now = self.clock()
        days = {_day(now), _day(now - 86400.0)}
        taken = 0
        paths = [path for path in sorted(Path(folder).glob('*/*.jsonl'))
                 if path.stem in days]
        for path in paths:
            try:
                check_name(path.parent.name)
            except ValueError:
                continue
            rows = []
            with open(path, encoding='utf-8', errors='replace') as stream:
                for line in stream:
                    message = _json(line)
                    if message is not None and isinstance(message.get('seq'), int):
                        rows.append(message)
            for message in sorted(rows, key=lambda m: m['seq']):
                kind = message.pop('kind', None)
                if kind in FORWARDED and self._take(path.parent.name, kind, message, None,
                                                    True) is not None:
                    taken += 1
        return taken

    def take(self, name, payload, retained=False):
        """
        Take one MQTT message; return the update to push to the browsers, or None.

        The update is ``{'buoy': name, 'row': its summary, 'points': [[t, depth, sp]],
        'hold': a hold ended or None}``.
        """
        try:
            buoy, kind = parse_topic(name)
        except ValueError:
            return None
        message = _json(payload)
        if message is None:
            return None
        return self._take(buoy, kind, message, self.clock(), retained)

    def _take(self, buoy, kind, message, received, retained):
        with self._lock:
            state = self.buoys.get(buoy)
            if state is None:
                if len(self.buoys) >= MAX_BUOYS:
                    return None
                state = self.buoys[buoy] = _Buoy()
            t = _number(message.get('t'))
            seq = message.get('seq')
            points = []
            hold = None
            if kind == STATUS:
                state.status = message
            elif t is None or not isinstance(seq, int):
                return None
            elif kind == TELEMETRY:
                if state.telemetry is None or seq >= state.telemetry.get('seq', 0):
                    state.telemetry = message
                    state.received = received if received is not None else t
                    state.late = (received is not None and not retained
                                  and received - t > self.backlog_after)
                if seq > state.last_seq:
                    state.last_seq = seq
                    point = [t, _number(message.get('depth')), _number(message.get('sp'))]
                    state.points.append(point)
                    points.append(point)
            elif kind == EVENT:
                if message.get('event') == 'hold_ended' and seq not in state.hold_seqs:
                    state.hold_seqs.add(seq)
                    hold = _hold(message)
                    state.holds.append(hold)
                    if _day(t) == _day(self.clock()):
                        state.day_holds.append(hold)
                elif message.get('event') == 'safety':
                    if state.safety is None or seq >= state.safety.get('seq', 0):
                        state.safety = message
            elif kind == REPLY:
                state.reply = message
            return {'buoy': buoy, 'row': self._row(buoy, state), 'points': points,
                    'hold': hold}

    def link_state(self, state, now):
        """Return LIVE, STALE, OFFLINE, BACKLOG or UNKNOWN for a buoy's state now."""
        if state.status is not None and state.status.get('state') == 'offline':
            return OFFLINE
        if state.telemetry is None:
            return UNKNOWN if state.status is None else STALE
        if state.late and state.received is not None and now - state.received < (
                self.stale_after):
            return BACKLOG
        age = now - _number(state.telemetry.get('t'))
        return STALE if age > self.stale_after else LIVE

    def _row(self, buoy, state):
        now = self.clock()
        data = state.telemetry or {}
        t = _number(data.get('t'))
        safety = state.safety or {}
        return {'buoy': buoy, 'state': self.link_state(state, now),
                'link': (state.status or {}).get('state'),
                'age_s': None if t is None else round(now - t, 1),
                'cast': data.get('cast'), 'plan': data.get('plan'), 'seg': data.get('seg'),
                'mission': data.get('mission'), 'ctrl': data.get('ctrl'),
                'hz': data.get('hz'),
                'depth': data.get('depth'), 'sp': data.get('sp'),
                'safety': data.get('safety') or safety.get('state'),
                'latched': bool(data.get('latched') if 'latched' in data
                                else safety.get('latched')),
                'latched_holds': list(safety.get('holds') or [])[:8],
                'dropped': data.get('dropped'), 'seq': data.get('seq'),
                'holds': list(state.holds)[-5:]}

    def rows(self):
        """Return every buoy's summary, by name."""
        with self._lock:
            return [self._row(buoy, state) for buoy, state in sorted(self.buoys.items())]

    def detail(self, buoy, hours):
        """Return one buoy's summary, its points of the last ``hours`` and its day's holds."""
        with self._lock:
            state = self.buoys.get(buoy)
            if state is None:
                raise KeyError(buoy)
            since = self.clock() - hours * 3600.0
            return {'row': self._row(buoy, state),
                    'points': [p for p in state.points if p[0] >= since],
                    'day_holds': list(state.day_holds)}

    def day_holds(self):
        """Return ``{buoy: [hold, ...]}`` of the UTC day."""
        with self._lock:
            today = _day(self.clock())
            return {buoy: [h for h in state.day_holds if _day(h['t']) == today]
                    for buoy, state in sorted(self.buoys.items())}


def _hold(message):
    scores = message.get('scores') if isinstance(message.get('scores'), dict) else {}
    return {'t': _number(message.get('t')), 'seq': message.get('seq'),
            'plan': message.get('plan'), 'seg': message.get('seg'),
            'target': _number(message.get('target')), 'mse': _number(scores.get('mse')),
            'mean': _number(scores.get('mean')), 'max_abs': _number(scores.get('max_abs')),
            'n': scores.get('n'), 's': _number(scores.get('s')), 'ended': scores.get('ended'),
            'settled': _number(scores.get('settled'))}


class Sessions:
    """
    Signed session cookies: ``base64(user|expiry).hmac`` with a key made at start.

    The key lives in this process only: a restarted page asks everyone to log in again.
    """

    def __init__(self, lifetime=SESSION_S, clock=time.time, key=None):
        self.key = key or secrets.token_bytes(32)
        self.lifetime = float(lifetime)
        self.clock = clock

    def _mac(self, body):
        return hmac.new(self.key, body.encode('ascii'), hashlib.sha256).hexdigest()

    def make(self, user):
        """Return the cookie value of a new session of ``user``."""
        body = base64.urlsafe_b64encode(
            f'{user}|{int(self.clock() + self.lifetime)}'.encode()).decode('ascii')
        return f'{body}.{self._mac(body)}'

    def user(self, value):
        """Return the user of a cookie value; raise ValueError (why) if forged or expired."""
        if not isinstance(value, str) or len(value) > 512 or value.count('.') != 1:
            raise ValueError('malformed session cookie')
        body, mac = value.split('.')
        if not hmac.compare_digest(self._mac(body), mac):
            raise ValueError('session cookie not signed by this server (forged, or from '
                             'before it restarted)')
        user, expiry = base64.urlsafe_b64decode(body.encode('ascii')).decode().split('|')
        if int(expiry) < self.clock():
            raise ValueError('session expired')
        return user


class BrokerLogin:
    """
    Checks a login against the broker itself: an MQTT connect with those credentials.

    Mosquitto holds the accounts (its password file stores only salted hashes), so the
    broker is the one place that can say whether a password is right, for any broker, not
    only one made by tools/broker.py, and a password changed there counts here at once. Which
    accounts may see the page is this page's own list, ``allowed`` (the operators and
    readers): Mosquitto grants any subscription and only filters what it delivers, so the
    broker cannot tell a buoy's account from a reader's at connect time. A name not in the
    list is refused after the broker checked its password, so the list is not probed by
    guessing names.
    """

    def __init__(self, host, port, ca_file, allowed, timeout=LOGIN_TIMEOUT):
        self.host = host
        self.port = port
        self.ca_file = ca_file
        self.allowed = frozenset(allowed)
        self.timeout = timeout

    def check(self, user, password):
        """Return None if ``user`` may log in, else the reason (blocking; up to ``timeout``)."""
        try:
            check_name(user, 'user')
        except ValueError:
            return 'unknown user or wrong password'
        link = MqttLink(f'tether-login-{secrets.token_hex(6)}', self.host, self.port,
                        self.ca_file, user, password, keepalive=10.0, reconnect=(30.0, 30.0),
                        subscriptions=(f'{ROOT}/+/{STATUS}',))
        link.start()
        try:
            seen = link.wait_for(lambda events: any(kind == FAILED for kind, _ in events) or any(
                kind == SUBSCRIBED for kind, _ in events), self.timeout)
        finally:
            link.stop()
        if any(kind == FAILED and 'refused' in str(detail) for kind, detail in seen):
            return 'unknown user or wrong password'
        if any(kind == FAILED for kind, _ in seen) or not any(
                kind == CONNECTED for kind, _ in seen):
            return 'the broker cannot be reached to check the login: try again later'
        if any(kind == SUBSCRIBED and detail for kind, detail in seen) or (
                user not in self.allowed):
            return ('this account may not read the fleet here (an operator or reader account '
                    'the page allows is needed)')
        return None


def plotly_js():
    """Return the path of plotly.min.js inside the installed ``plotly`` package."""
    spec = importlib.util.find_spec('plotly')
    if spec is None or not spec.submodule_search_locations:
        raise LinkError('the plotly package is not installed (requirements/runtime.txt)')
    path = Path(list(spec.submodule_search_locations)[0]) / 'package_data' / 'plotly.min.js'
    if not path.is_file():
        raise LinkError(f'plotly.js is not where the plotly package keeps it: {path}')
    return path


def is_loopback(host):
    """Return whether ``host`` (an address or ``localhost``) is on this machine only."""
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


HEADERS = {
    'Content-Security-Policy': "default-src 'self'; style-src 'self' 'unsafe-inline'; "
                               "img-src 'self' data:; frame-ancestors 'none'",
    'X-Content-Type-Options': 'nosniff',
    'Referrer-Policy': 'no-referrer',
    'Cache-Control': 'no-store',
}


def _error(status, message):
    return web.json_response({'error': message}, status=status, headers=HEADERS)


@web.middleware
async def _guard(request, handler):
    """Refuse oversized queries, add the security headers, never show a traceback."""
    if len(request.query_string) > MAX_QUERY:
        return _error(414, f'query of {len(request.query_string)} characters: at most '
                      f'{MAX_QUERY}')
    try:
        response = await handler(request)
    except web.HTTPException as error:
        if error.status >= 400:
            return _error(error.status, error.reason)
        raise
    except asyncio.CancelledError:
        raise
    except Exception as error:  # any other: said in the log, not to the browser
        request.app.logger.error('fleet page: %s %s failed: %r', request.method, request.path,
                                 error)
        return _error(500, 'internal error (in the server log)')
    for key, value in HEADERS.items():
        response.headers.setdefault(key, value)
    return response


def _session(request):
    """Return the logged-in user; raise a 401/redirect for none or a bad cookie."""
    value = request.cookies.get(COOKIE)
    if value is None:
        if request.path == '/':
            raise web.HTTPSeeOther('/login')
        raise web.HTTPUnauthorized(reason='log in first (POST /login)')
    try:
        return request.app['sessions'].user(value)
    except (ValueError, UnicodeError) as error:
        raise web.HTTPUnauthorized(reason=f'{error}: log in again at /login') from None


async def _login_form(request):
    return web.Response(text=LOGIN_PAGE.replace('{note}', ''), content_type='text/html')


def _escape(text):
    return (str(text)[:200].replace('&', '&amp;').replace('<', '&lt;').replace('>', '&gt;')
            .replace('"', '&quot;'))


async def _login(request):
    form = await request.post()
    user = str(form.get('user', ''))[:64]
    password = str(form.get('password', ''))[:256]
    app = request.app
    if not user or not password:
        reason = 'user and password are needed'
    else:
        async with app['login_slots']:
            reason = await asyncio.get_running_loop().run_in_executor(
                None, app['login'].check, user, password)
    if reason is not None:
        await asyncio.sleep(LOGIN_FAILURE_DELAY)
        return web.Response(status=401, content_type='text/html', text=LOGIN_PAGE.replace(
            '{note}', f'<p class="error" id="error">Login refused: {_escape(reason)}</p>'))
    response = web.Response(status=303, headers={'Location': '/'})
    response.set_cookie(COOKIE, app['sessions'].make(user), max_age=int(SESSION_S),
                        httponly=True, samesite='Strict', secure=app['tls'], path='/')
    return response


async def _logout(request):
    response = web.Response(status=303, headers={'Location': '/login'})
    response.del_cookie(COOKIE, path='/')
    return response


async def _page(request):
    user = _session(request)
    return web.Response(text=PAGE.replace('{user}', _escape(user)), content_type='text/html')


async def _fleet(request):
    _session(request)
    return web.json_response({'buoys': request.app['fleet'].rows(),
                              'day_holds': request.app['fleet'].day_holds(),
                              'now': request.app['fleet'].clock()})


async def _buoy(request):
    _session(request)
    name = request.match_info['name']
    try:
        check_name(name)
    except ValueError as error:
        raise web.HTTPBadRequest(reason=str(error)) from None
    text = request.query.get('hours', '3')
    try:
        hours = float(text)
    except ValueError:
        raise web.HTTPBadRequest(reason=f'hours: expected a number, got {text[:20]!r}') from None
    limit = request.app['fleet'].history_s / 3600.0
    if not 0.0 < hours <= limit:
        raise web.HTTPBadRequest(reason=f'hours: expected more than 0 and at most {limit:g}')
    try:
        return web.json_response(request.app['fleet'].detail(name, hours))
    except KeyError:
        raise web.HTTPNotFound(reason=f'unknown buoy {name!r}: no message from it') from None


async def _events(request):
    """Server-Sent Events: ``update`` for each message, ``fleet`` every TICK s."""
    _session(request)
    response = web.StreamResponse(headers={'Content-Type': 'text/event-stream',
                                           'Cache-Control': 'no-store',
                                           'X-Accel-Buffering': 'no'})
    await response.prepare(request)
    queue = asyncio.Queue(MAX_QUEUED)
    clients = request.app['clients']
    clients.add(queue)
    try:
        await response.write(b'retry: 2000\n\n')
        while True:
            try:
                kind, data = await asyncio.wait_for(queue.get(), HEARTBEAT)
            except asyncio.TimeoutError:
                await response.write(b': still here\n\n')
                continue
            if kind is None:
                break
            await response.write(f'event: {kind}\ndata: {json.dumps(data)}\n\n'.encode())
    except (ConnectionResetError, ConnectionError):
        pass
    finally:
        clients.discard(queue)
    return response


def _push(app, kind, data):
    """Queue an event for every browser (on the loop's thread); drop one that lags."""
    for queue in list(app['clients']):
        try:
            queue.put_nowait((kind, data))
        except asyncio.QueueFull:
            app['clients'].discard(queue)
            queue.get_nowait()
            queue.put_nowait((None, None))


async def _ticker(app):
    while True:
        await asyncio.sleep(TICK)
        if app['clients']:
            _push(app, 'fleet', {'buoys': app['fleet'].rows()})


async def _asset(request):
    _session(request)
    return web.FileResponse(request.app['plotly'], headers={
        'Content-Type': 'application/javascript', 'Cache-Control': 'private, max-age=3600'})


async def _app_js(request):
    return web.Response(text=APP_JS, content_type='application/javascript')


def make_app(fleet, login, tls=False, sessions=None):
    """
    Return the aiohttp application of the page.

    Parameters
    ----------
    fleet : Fleet
        What it shows.
    login : object
        ``check(user, password)`` returning None or why not (a :class:`BrokerLogin`).
    tls : bool
        Served over TLS: the cookie is then marked Secure.
    sessions : Sessions, optional
        The cookie signer (a new key by default).

    """
    app = web.Application(middlewares=[_guard], client_max_size=MAX_BODY)
    app['fleet'] = fleet
    app['login'] = login
    app['login_slots'] = asyncio.Semaphore(MAX_LOGIN_CHECKS)
    app['sessions'] = sessions or Sessions()
    app['tls'] = bool(tls)
    app['clients'] = set()
    app['plotly'] = plotly_js()
    app.router.add_get('/login', _login_form)
    app.router.add_post('/login', _login)
    app.router.add_post('/logout', _logout)
    app.router.add_get('/', _page)
    app.router.add_get('/api/fleet', _fleet)
    app.router.add_get('/api/buoy/{name}', _buoy)
    app.router.add_get('/events', _events)
    app.router.add_get('/static/plotly.min.js', _asset)
    app.router.add_get('/static/fleet.js', _app_js)

    async def background(app):
        task = asyncio.create_task(_ticker(app))
        yield
        task.cancel()

    async def end_streams(app):
        # Before the server waits for its handlers: each event stream ends at once.
        for queue in list(app['clients']):
            while not queue.empty():
                queue.get_nowait()
            queue.put_nowait((None, None))
    app.cleanup_ctx.append(background)
    app.on_shutdown.append(end_streams)
    return app


def feed(app, loop):
    """Return the MQTT message handler that takes a message and pushes what changed."""
    fleet = app['fleet']

    def handler(name, payload, retained):
        update = fleet.take(name, payload, retained)
        if update is not None:
            loop.call_soon_threadsafe(_push, app, 'update', update)
    return handler


LOGIN_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>tether fleet: log in</title>
<style>body{font-family:sans-serif;margin:3em}.error{color:#b00}</style></head>
<body><h1>tether fleet</h1>{note}
<form method="post" action="/login">
<p><label>Account <input name="user" id="user" autocomplete="username"></label></p>
<p><label>Password <input name="password" id="password" type="password"
 autocomplete="current-password"></label></p>
<p><button type="submit" id="login">Log in</button></p></form>
<p>The broker's operator or reader account. Read-only: commands go by <code>shore send</code>.</p>
</body></html>
"""

PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>tether fleet</title>
<style>
body{font-family:sans-serif;margin:1em 2em}
table{border-collapse:collapse}td,th{padding:2px 8px;border-bottom:1px solid #ddd;
text-align:left}
.state{font-weight:bold;padding:1px 6px;border-radius:4px;color:#fff}
.live{background:#2a2}.stale{background:#c80}.offline{background:#b22}
.backlog{background:#36c}.unknown{background:#888}
.latched{color:#b22;font-weight:bold}
.plots{display:flex;flex-wrap:wrap}.plot{width:560px;height:300px}
#stream{color:#888}
</style></head>
<body>
<h1>tether fleet</h1>
<form method="post" action="/logout">logged in as <b id="who">{user}</b>
 <button type="submit">Log out</button> <span id="stream">connecting...</span></form>
<table id="fleet"><thead><tr><th>buoy</th><th>state</th><th>seen s ago</th><th>cast</th>
<th>plan/seg</th><th>mission</th><th>controller</th><th>depth m</th><th>setpoint m</th>
<th>pulse Hz</th>
<th>safety</th><th>latched</th><th>last holds (MSE m&sup2;)</th></tr></thead>
<tbody></tbody></table>
<h2>Depth and setpoint, last hours</h2><div class="plots" id="plots"></div>
<h2>Today's holds (UTC day)</h2><div class="plot" id="holds"></div>
<script src="/static/plotly.min.js"></script>
<script src="/static/fleet.js"></script>
</body></html>
"""

APP_JS = r"""'use strict';
const buoys = {};
const fmt = (v, d) => (v === null || v === undefined) ? '-' :
  (typeof v === 'number' ? v.toFixed(d === undefined ? 3 : d) : String(v));
const text = (v) => (v === null || v === undefined) ? '-' : String(v);

function cell(tr, value, cls) {
  const td = document.createElement('td');
  td.textContent = value;
  if (cls) td.className = cls;
  tr.appendChild(td);
  return td;
}

function drawRow(row) {
  const body = document.querySelector('#fleet tbody');
  let tr = document.getElementById('row-' + row.buoy);
  if (!tr) {
    tr = document.createElement('tr');
    tr.id = 'row-' + row.buoy;
    const rows = Array.from(body.children);
    const after = rows.find(r => r.id > tr.id);
    body.insertBefore(tr, after || null);
  }
  tr.replaceChildren();
  tr.dataset.state = row.state;
  cell(tr, row.buoy);
  const badge = document.createElement('span');
  badge.className = 'state ' + row.state;
  badge.textContent = row.state;
  tr.appendChild(document.createElement('td')).appendChild(badge);
  cell(tr, fmt(row.age_s, 1));
  cell(tr, text(row.cast));
  cell(tr, text(row.plan) + ' / ' + text(row.seg));
  cell(tr, text(row.mission), 'mission');
  cell(tr, text(row.ctrl));
  cell(tr, fmt(row.depth), 'depth');
  cell(tr, fmt(row.sp), 'sp');
  cell(tr, fmt(row.hz, 1));
  cell(tr, text(row.safety));
  cell(tr, row.latched ? ('LATCHED ' + (row.latched_holds || []).join(', ')) : 'no',
       row.latched ? 'latched' : '');
  cell(tr, (row.holds || []).map(h => h.target + ' m: ' +
       (h.mse === null ? '-' : h.mse.toExponential(1))).join('; ') || '-');
}

function plotFor(name) {
  if (buoys[name]) return buoys[name];
  const div = document.createElement('div');
  div.className = 'plot';
  div.id = 'plot-' + name;
  const plots = document.getElementById('plots');
  plots.appendChild(div);
  buoys[name] = {div: div, ready: false, queued: [], count: 0};
  fetch('/api/buoy/' + encodeURIComponent(name) + '?hours=3').then(r => r.json()).then(d => {
    const pts = d.points.concat(buoys[name].queued);
    const x = pts.map(p => new Date(p[0] * 1000));
    Plotly.newPlot(div, [
      {x: x, y: pts.map(p => p[1]), name: 'depth', mode: 'lines'},
      {x: x, y: pts.map(p => p[2]), name: 'setpoint', mode: 'lines', line: {dash: 'dot'}}],
      {title: {text: name}, margin: {t: 40, l: 50, r: 10, b: 40},
       yaxis: {title: {text: 'depth, m'}, autorange: 'reversed'},
       xaxis: {title: {text: 'UTC'}}}, {displaylogo: false, responsive: true});
    buoys[name].ready = true;
    buoys[name].count = pts.length;
    div.dataset.points = String(pts.length);
  });
  return buoys[name];
}

function addPoints(name, points) {
  const plot = plotFor(name);
  if (!points.length) return;
  if (!plot.ready) { plot.queued.push(...points); return; }
  Plotly.extendTraces(plot.div, {
    x: [points.map(p => new Date(p[0] * 1000)), points.map(p => new Date(p[0] * 1000))],
    y: [points.map(p => p[1]), points.map(p => p[2])]}, [0, 1], 20000);
  plot.count += points.length;
  plot.div.dataset.points = String(plot.count);
}

function drawHolds(dayHolds) {
  const traces = Object.keys(dayHolds).map(name => ({
    name: name, mode: 'markers', type: 'scatter',
    x: dayHolds[name].map(h => new Date(h.t * 1000)),
    y: dayHolds[name].map(h => h.mse),
    text: dayHolds[name].map(h => 'plan ' + h.plan + ' seg ' + h.seg + ', ' + h.target + ' m')
  }));
  Plotly.react('holds', traces, {margin: {t: 20, l: 60, r: 10, b: 40},
    yaxis: {title: {text: 'hold MSE, m²'}, type: 'log'}, xaxis: {title: {text: 'UTC'}}},
    {displaylogo: false});
}

let dayHolds = {};
fetch('/api/fleet').then(r => r.json()).then(d => {
  d.buoys.forEach(row => { drawRow(row); plotFor(row.buoy); });
  dayHolds = d.day_holds;
  drawHolds(dayHolds);
  const events = new EventSource('/events');
  const stream = document.getElementById('stream');
  events.onopen = () => { stream.textContent = 'live'; };
  events.onerror = () => { stream.textContent = 'reconnecting...'; };
  events.addEventListener('update', e => {
    const u = JSON.parse(e.data);
    drawRow(u.row);
    addPoints(u.buoy, u.points);
    if (u.hold) {
      (dayHolds[u.buoy] = dayHolds[u.buoy] || []).push(u.hold);
      drawHolds(dayHolds);
    }
  });
  events.addEventListener('fleet', e => JSON.parse(e.data).buoys.forEach(drawRow));
});
"""
