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
The fleet page against two real buoys: one-process stacks, each with its ``shore_link``.

An operator logs in in headless Chromium, sees both buoys live, sends a cast to one with
``shore send`` and watches its plot move, then sees the other marked offline when its
``shore_link`` is killed (the broker's Last Will). Marked ``ros``: it starts node processes.
"""

import os
from pathlib import Path
import shutil

import pytest
from std_msgs.msg import String
from test_fleet_page import browser  # noqa: F401 (a fixture)
from test_fleet_page import log_in
from test_fleet_page import Page
from test_fleet_page import password
from test_fleet_page import plotted
from test_fleet_page import row_state
from test_fleet_page import wait
from test_ros_shore import BENCH
from test_ros_shore import CAST
from test_ros_shore import shore
from tether_mpc.nodes.qos import LATCHED_QOS
from tether_mpc.stack import NODES
from tether_mpc.stack import scaled
from tether_mpc.tools.broker import Broker

pytestmark = pytest.mark.ros

# Where the screenshot is also copied when asked (the one in docs/ is made so).
SCREENSHOT_COPY = 'TETHER_FLEET_SCREENSHOT'


def shown_depth(driver, buoy):
    """Return the depth the buoy's row shows, m (0 while none)."""
    text = driver.execute_script(
        f"const c = document.querySelector('#row-{buoy} .depth'); return c && c.textContent")
    try:
        return float(text)
    except (TypeError, ValueError):
        return 0.0


def test_an_operator_watches_a_cast_and_a_buoy_lost_in_chromium(
        stacks, start_stack, tmp_path, browser):  # noqa: F811
    broker = Broker(tmp_path / 'broker', buoys=('b1', 'b2'), operators=('operator',),
                    readers=('shore',)).start()
    runs = {}
    probes = {}
    for buoy in ('b1', 'b2'):
        sets = [f'shore_link.mqtt_port={broker.port}', f'shore_link.mqtt_ca_file={broker.ca}',
                f'shore_link.mqtt_password_file={broker.secret(buoy)}',
                f'shore_link.outbox_path={tmp_path / (buoy + ".sqlite3")}',
                'shore_link.telemetry_period=0.5', 'shore_link.reconnect_max=1.0']
        runs[buoy], probes[buoy] = start_stack(f'/{buoy}', nodes=NODES + ('shore_link',),
                                               params=[BENCH], sets=sets, one_process=True)
    page = None
    try:
        page = Page(broker, tmp_path)
        log_in(browser, page.url, 'operator', 'wrong')
        assert wait(lambda: 'Login refused' in browser.page_source, scaled(10))
        log_in(browser, page.url, 'operator', password(broker, 'operator'))
        assert wait(lambda: row_state(browser, 'b1') == row_state(browser, 'b2') == 'live',
                    scaled(60)), runs['b1'].log('shore_link')
        # A mission's state (no mission node here: the probe says it) reaches the page too.
        mission = probes['b1'].publisher(String, 'mission_state', LATCHED_QOS)
        mission.publish(String(data='{"name": "night", "state": "running", "utc": null}'))
        assert wait(lambda: browser.find_element('css selector', '#row-b1 .mission').text
                    == 'running', scaled(20)), runs['b1'].log('shore_link')
        cast = tmp_path / 'cast.yaml'
        cast.write_text(CAST)
        sent = shore(broker, 'operator', 'send', 'b1', '--cast', str(cast))
        assert sent.returncode == 0, sent.stderr
        assert wait(lambda: shown_depth(browser, 'b1') > 0.2, scaled(20))  # down, live
        drawn = plotted(browser, 'b1')
        assert wait(lambda: plotted(browser, 'b1') > drawn + 3, scaled(10))
        # The hold of the cast ends and is scored: in the buoy's row and on the day's plot.
        assert wait(lambda: '0.5 m:' in browser.find_element('id', 'row-b1').text,
                    scaled(30)), runs['b1'].log('shore_link')
        runs['b2'].kill('shore_link')
        assert wait(lambda: row_state(browser, 'b2') == 'offline', scaled(20))
        assert row_state(browser, 'b1') == 'live'
        shot = tmp_path / 'fleet_page.png'
        browser.save_screenshot(str(shot))
        print(f'screenshot: {shot}')
        if os.environ.get(SCREENSHOT_COPY):
            shutil.copy(shot, Path(os.environ[SCREENSHOT_COPY]))
        assert page.stop() == 0
    finally:
        if page is not None and page.process.poll() is None:
            page.stop()
        broker.stop()
