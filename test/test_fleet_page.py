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
The fleet page (``shore serve``): its state of each buoy, its login, its errors, its browser.

A real Mosquitto, the page as its own process, and buoys that are processes speaking the
buoy's MQTT exactly as ``shore_link`` does (the same payload builders, the same retained
status and Last Will); test_ros_fleet_page.py does it with real ``shore_link`` nodes. Run as
a script, this file is one such buoy: ``python test_fleet_page.py PORT CA SECRET NAME``.
"""

import http.cookiejar
import json
import math
import os
from pathlib import Path
import signal
import ssl
import subprocess
import sys
import time
import urllib.error
import urllib.parse
import urllib.request

import pytest
from tether_mpc.core.shore_protocol import encode
from tether_mpc.core.shore_protocol import hold_event
from tether_mpc.core.shore_protocol import telemetry
from tether_mpc.tools.broker import Broker
from tether_mpc.tools.broker import free_port
from tether_mpc.tools.fleet_page import BACKLOG
from tether_mpc.tools.fleet_page import Fleet
from tether_mpc.tools.fleet_page import LIVE
from tether_mpc.tools.fleet_page import OFFLINE
from tether_mpc.tools.fleet_page import Sessions
from tether_mpc.tools.fleet_page import STALE

HOST = '127.0.0.1'
T0 = 1.8e9


class Clock:
    def __init__(self, now=T0):
        self.now = now

    def __call__(self):
        return self.now


def tele(seq, t, depth=1.0, cast='holding'):
    state = {'state': cast, 'plan': 1, 'segment': 1, 'segments': 2}
    return encode(telemetry(seq, t, depth, depth, state))


def test_a_buoy_is_live_stale_backlogged_or_offline_by_what_it_sent_and_when():
    clock = Clock()
    fleet = Fleet(stale_after=30.0, backlog_after=20.0, clock=clock)
    fleet.take('tether/b1/status', b'{"state":"online","t":1.8e9,"seq":0}', True)
    update = fleet.take('tether/b1/telemetry', tele(1, T0 - 1.0))
    assert update['row']['state'] == LIVE and update['points'] == [[T0 - 1.0, 1.0, 1.0]]
    assert fleet.take('tether/b1/telemetry', tele(1, T0 - 1.0))['points'] == []  # once
    clock.now += 31.0
    assert fleet.rows()[0]['state'] == STALE
    # Back after an outage: its outbox drains, old messages arriving now.
    assert fleet.take('tether/b1/telemetry', tele(2, T0 + 2.0))['row']['state'] == BACKLOG
    assert fleet.take('tether/b1/telemetry', tele(3, clock.now))['row']['state'] == LIVE
    assert fleet.take('tether/b1/status', b'{"state":"offline","t":1.8e9}')['row'][
        'state'] == OFFLINE
    # A retained message is old by nature: not a backlog.
    fleet.take('tether/b2/telemetry', tele(7, clock.now - 25.0), True)
    assert fleet.detail('b2', 1.0)['row']['state'] == LIVE
    for bad in (b'not json', b'[1]', b'{"seq": "1", "t": 1}', b'{"seq": 1, "t": NaN}'):
        assert fleet.take('tether/b3/telemetry', bad) is None
    assert fleet.take('tether/+/telemetry', tele(1, T0)) is None
    with pytest.raises(KeyError):
        fleet.detail('nobody', 1.0)


def test_the_log_gives_the_hours_before_and_the_days_holds(tmp_path):
    day = T0 - T0 % 86400.0
    clock = Clock(day + 3600.0)
    folder = tmp_path / 'b1'
    folder.mkdir()
    ended = hold_event('hold_ended', 3, day + 60.0, {'plan': 1, 'segment': 1,
                                                     'target_depth': 0.5},
                       {'mse': 1e-4, 'mean': 0.001, 'max_abs': 0.02, 'n': 40, 's': 4.0,
                        'ended': 'time', 'settled': 1.0})
    yesterday = dict(ended, seq=1, t=day - 600.0)
    lines = [json.dumps({'kind': 'telemetry', **json.loads(tele(2, day + 30.0))}),
             json.dumps({'kind': 'event', **yesterday}), json.dumps({'kind': 'event', **ended}),
             'garbage']
    name = time.strftime('%Y-%m-%d', time.gmtime(day))
    (folder / f'{name}.jsonl').write_text('\n'.join(lines) + '\n')
    (folder / '2020-01-01.jsonl').write_text(lines[0] + '\n')  # too old to be read
    fleet = Fleet(clock=clock)
    assert fleet.load_log(tmp_path) == 3
    assert [h['seq'] for h in fleet.day_holds()['b1']] == [3]  # yesterday's not today's
    assert fleet.day_holds()['b1'][0]['mse'] == 1e-4
    assert fleet.detail('b1', 3.0)['points'] == [[day + 30.0, 1.0, 1.0]]
    assert fleet.rows()[0]['state'] == STALE


def test_a_session_cookie_is_signed_and_expires():
    clock = Clock()
    sessions = Sessions(lifetime=60.0, clock=clock)
    cookie = sessions.make('operator')
    assert sessions.user(cookie) == 'operator'
    body, mac = cookie.split('.')
    forged = Sessions(clock=clock).make('operator')
    for bad in (forged, body + '.' + '0' * 64, 'x', '', cookie + '.x', 'a' * 600):
        with pytest.raises(ValueError):
            sessions.user(bad)
    clock.now += 61.0
    with pytest.raises(ValueError, match='expired'):
        sessions.user(cookie)


# The page and its buoys as processes -------------------------------------------------------
def run_buoy(port, ca, secret, name, period=0.2):
    """Be one buoy: status, telemetry and hold events as shore_link sends them, a cast."""
    from tether_mpc.io.mqtt import CONNECTED
    from tether_mpc.io.mqtt import MqttLink
    from tether_mpc.io.mqtt import read_secret
    status = f'tether/{name}/status'
    link = MqttLink(f'tether-buoy-{name}', HOST, int(port), ca, name, read_secret(secret),
                    keepalive=5.0, reconnect=(0.2, 1.0),
                    will=(status, encode({'state': 'offline', 't': time.time(), 'seq': 0})))
    link.start()
    link.wait_for(lambda seen: any(kind == CONNECTED for kind, _ in seen), 10.0)
    link.publish(status, encode({'state': 'online', 't': time.time(), 'seq': 0,
                                 'since': time.time()}), retain=True)
    start = time.time()
    seq = 0
    while True:
        seq += 1
        age = time.time() - start
        depth = 0.5 + 0.4 * math.sin(age / 3.0)  # a yo-yo cast
        cast = {'state': 'moving', 'plan': 1, 'segment': 1 + int(age / 10.0) % 2,
                'segments': 2}
        link.publish(f'tether/{name}/telemetry', encode(telemetry(
            seq, time.time(), depth, depth + 0.01, cast, {'state': 'ok', 'latched': False},
            {'state': 'running', 'command_hz': 120.0 * math.cos(age / 3.0)})), retain=True)
        if seq % 10 == 0:
            seq += 1
            link.publish(f'tether/{name}/event', encode(hold_event(
                'hold_ended', seq, time.time(), {'plan': 1, 'segment': seq % 7,
                                                 'target_depth': 0.5},
                {'mse': 1e-5 * (1 + seq % 5), 'mean': 0.001, 'max_abs': 0.01, 'n': 20,
                 's': 2.0, 'ended': 'time', 'settled': 0.5})))
        time.sleep(period)


def wait(condition, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.1)
    return bool(condition())


class Page:
    """``shore serve`` as a process, and an HTTP client with its own cookie jar."""

    def __init__(self, broker, folder, extra=()):
        self.port = free_port()
        self.scheme = 'https' if '--cert' in extra else 'http'
        self.process = subprocess.Popen(
            [sys.executable, '-m', 'tether_mpc.tools.shore', '--host', HOST, '--port',
             str(broker.port), '--ca', broker.ca, '--user', 'shore', '--password-file',
             broker.secret('shore'), 'serve', '--web-port', str(self.port),
             '--stale-after', '3', '--allow', 'operator,shore', *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=folder)
        line = self.process.stdout.readline()
        assert 'fleet page on' in line, line + self.process.stderr.read()
        self.url = f'{self.scheme}://{HOST}:{self.port}'
        self.context = ssl.create_default_context(cafile=broker.ca)
        self.jar = http.cookiejar.CookieJar()
        self.opener = urllib.request.build_opener(
            urllib.request.HTTPCookieProcessor(self.jar),
            urllib.request.HTTPSHandler(context=self.context))

    def get(self, path, data=None, headers=None):
        """Return ``(status, body text)``."""
        request = urllib.request.Request(self.url + path, data=data, headers=headers or {})
        try:
            with self.opener.open(request, timeout=10) as answer:
                return answer.status, answer.read().decode()
        except urllib.error.HTTPError as error:
            return error.code, error.read().decode()

    def login(self, user, password):
        form = urllib.parse.urlencode({'user': user, 'password': password}).encode()
        return self.get('/login', form)

    def stop(self):
        self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout=10)
        finally:
            if self.process.poll() is None:
                self.process.kill()
                self.process.wait()


@pytest.fixture
def fleet_setup(tmp_path):
    """Start a broker with buoys b1 and b2; stop it and what the test started after it."""
    broker = Broker(tmp_path / 'broker', buoys=('b1', 'b2'), operators=('operator',),
                    readers=('shore',)).start()
    started = {'broker': broker, 'buoys': {}, 'pages': []}
    yield started
    for page in started['pages']:
        page.stop()
    for process in started['buoys'].values():
        if process.poll() is None:
            process.kill()
            process.wait()
    broker.stop()


def start_buoy(setup, name):
    broker = setup['broker']
    process = subprocess.Popen([sys.executable, __file__, str(broker.port), broker.ca,
                                broker.secret(name), name], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE)
    setup['buoys'][name] = process
    return process


def password(broker, name):
    return Path(broker.secret(name)).read_text().strip()


def test_the_page_needs_a_login_the_broker_takes_and_refuses_bad_input(fleet_setup, tmp_path):
    broker = fleet_setup['broker']
    start_buoy(fleet_setup, 'b1')
    page = Page(broker, tmp_path)
    fleet_setup['pages'].append(page)
    assert page.get('/api/fleet')[0] == 401
    status, body = page.get('/')
    assert status == 200 and 'id="password"' in body  # sent to the login form
    status, body = page.login('operator', 'wrong')
    assert status == 401 and 'Login refused: unknown user or wrong password' in body
    status, body = page.login('b1', password(broker, 'b1'))  # a buoy's account: not a reader
    assert status == 401 and 'may not read the fleet' in body
    assert not list(page.jar)
    status, body = page.login('shore', password(broker, 'shore'))
    assert status == 200 and 'logged in as <b id="who">shore</b>' in body
    cookie = next(iter(page.jar))
    assert cookie.has_nonstandard_attr('HttpOnly') and cookie.name == 'tether_session'
    assert wait(lambda: any(row['buoy'] == 'b1' and row['state'] == 'live' for row in
                            json.loads(page.get('/api/fleet')[1])['buoys']), 10.0)
    status, body = page.get('/api/buoy/b1?hours=1')
    assert status == 200 and json.loads(body)['points']
    for path, code, said in (('/api/buoy/b9', 404, 'unknown buoy'),
                             ('/api/buoy/b..%2F', 400, 'buoy name'),
                             ('/api/buoy/b1?hours=1e9', 400, 'hours'),
                             ('/api/buoy/b1?hours=x', 400, 'hours'),
                             ('/api/buoy/b1?' + 'x' * 2000, 414, 'at most 512'),
                             ('/nothing', 404, 'Not Found')):
        status, body = page.get(path)
        assert status == code and said in json.loads(body)['error'], (path, body)
        assert 'Traceback' not in body
    status, body = page.get('/login', b'user=' + b'x' * 10000)
    assert status == 413 and 'Traceback' not in body
    # A forged cookie: refused, saying so.
    jar = page.jar
    forged = Sessions().make('shore')
    page.opener = urllib.request.build_opener()
    status, body = page.get('/api/fleet', headers={'Cookie': f'tether_session={forged}'})
    assert status == 401 and 'not signed by this server' in json.loads(body)['error']
    page.opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(jar))
    # Pushed, not polled: the event stream carries each telemetry message as it comes.
    request = urllib.request.Request(page.url + '/events')
    with page.opener.open(request, timeout=10) as stream:
        assert stream.headers['Content-Type'].startswith('text/event-stream')
        kinds = []
        while 'update' not in kinds:
            line = stream.readline().decode()
            if line.startswith('event: '):
                kinds.append(line.split()[1])
            if line.startswith('data: ') and kinds[-1] == 'update':
                update = json.loads(line[6:])
                assert update['buoy'] == 'b1' and update['points']
    assert page.stop() == 0
    assert 'Traceback' not in page.process.stderr.read()


def test_the_page_over_tls_and_never_in_clear_off_loopback(fleet_setup, tmp_path):
    broker = fleet_setup['broker']
    shore = [sys.executable, '-m', 'tether_mpc.tools.shore', '--host', HOST, '--port',
             str(broker.port), '--ca', broker.ca, '--user', 'shore', '--password-file',
             broker.secret('shore'), 'serve', '--duration', '1']
    clear = subprocess.run(shore + ['--listen', '0.0.0.0'], capture_output=True, text=True,
                           timeout=30)
    assert clear.returncode == 2 and 'needs TLS' in clear.stderr
    certs = broker.folder  # the broker's CA signs the page's certificate too
    page = Page(broker, tmp_path, ('--cert', str(certs / 'server.crt'), '--key',
                                   str(certs / 'server.key')))
    fleet_setup['pages'].append(page)
    status, body = page.login('operator', password(broker, 'operator'))
    assert status == 200 and 'logged in as' in body
    assert next(iter(page.jar)).secure


@pytest.fixture
def browser():
    """Start a headless Chromium driven by selenium (Debian's chromium, chromium-driver)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    if not os.path.exists('/usr/bin/chromedriver'):
        pytest.fail('chromium-driver is not installed: apt-get install -y chromium '
                    'chromium-driver (scripts/test.sh does it as root)')
    options = webdriver.ChromeOptions()
    options.binary_location = '/usr/bin/chromium'
    for argument in ('--headless=new', '--no-sandbox', '--disable-gpu',
                     '--disable-dev-shm-usage', '--window-size=1300,1100',
                     '--disable-background-networking', '--no-first-run'):
        options.add_argument(argument)
    driver = webdriver.Chrome(options=options, service=Service('/usr/bin/chromedriver'))
    yield driver
    driver.quit()


def row_state(driver, buoy):
    from selenium.common.exceptions import WebDriverException
    try:
        return driver.find_element('id', f'row-{buoy}').get_attribute('data-state')
    except WebDriverException:
        return None


def plotted(driver, buoy):
    from selenium.common.exceptions import WebDriverException
    try:
        return int(driver.find_element('id', f'plot-{buoy}').get_attribute('data-points') or 0)
    except WebDriverException:
        return 0


def log_in(driver, url, user, secret):
    driver.get(url + '/')
    driver.find_element('id', 'user').send_keys(user)
    driver.find_element('id', 'password').send_keys(secret)
    driver.find_element('id', 'login').click()


def test_an_operator_watches_two_buoys_in_chromium(fleet_setup, tmp_path, browser):
    broker = fleet_setup['broker']
    for name in ('b1', 'b2'):
        start_buoy(fleet_setup, name)
    page = Page(broker, tmp_path)
    fleet_setup['pages'].append(page)
    log_in(browser, page.url, 'operator', 'not the password')
    assert wait(lambda: 'Login refused' in browser.page_source, 10.0)
    assert browser.find_element('id', 'error').text.startswith('Login refused')
    log_in(browser, page.url, 'operator', password(broker, 'operator'))
    assert wait(lambda: row_state(browser, 'b1') == row_state(browser, 'b2') == 'live', 20.0)
    assert browser.find_element('id', 'who').text == 'operator'
    # The plot moves: points pushed and drawn, the depth shown changing.
    drawn = plotted(browser, 'b1')
    depth = browser.find_element('css selector', '#row-b1 .depth').text
    assert wait(lambda: plotted(browser, 'b1') > drawn + 5, 10.0)
    assert browser.find_element('css selector', '#row-b1 .depth').text != depth
    assert browser.execute_script(
        "return document.getElementById('plot-b1').data[0].y.length") >= drawn + 5
    # b2's link killed: the broker's Last Will marks it offline; b1 stays live.
    fleet_setup['buoys']['b2'].kill()
    assert wait(lambda: row_state(browser, 'b2') == 'offline', 15.0)
    assert row_state(browser, 'b1') == 'live'
    assert wait(lambda: browser.execute_script(
        "const d = document.getElementById('holds').data; return d && d.length"), 15.0)
    shot = tmp_path / 'fleet_page.png'
    browser.save_screenshot(str(shot))
    print(f'screenshot: {shot}')
    assert shot.stat().st_size > 10000


if __name__ == '__main__':
    run_buoy(*sys.argv[1:5])
