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
Test set-up: ROS 2 traffic on this machine, in a domain of the test run's own.

And the fixtures with which process-level tests start stacks and are sure to stop them.
"""

import os
import subprocess

import pytest

# Forced, not defaulted: a test must never multicast onto the machine's network.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(100 + os.getpid() % 100)


def pytest_configure(config):
    """Measure how slow this machine is now, once, before any stack starts (stack.time_scale)."""
    from tether_mpc.stack import time_scale
    time_scale()


def pytest_report_header(config):
    """Say by how much the process tests' deadlines stretch on this machine."""
    from tether_mpc.stack import TIME_SCALE_VARIABLE
    return (f'deadlines x {os.environ[TIME_SCALE_VARIABLE]} ({TIME_SCALE_VARIABLE}; '
            'tether_mpc/stack.py)')


@pytest.fixture
def stacks():
    """Stacks, probes, processes and emulated boards a test starts, ended after it, last first."""
    from tether_mpc.tools.emulator import PtyBoard
    from tether_mpc.stack import Stack
    started = []
    yield started
    for item in reversed(started):
        if isinstance(item, Stack):
            item.stop()
        elif isinstance(item, subprocess.Popen):
            if item.poll() is None:
                item.kill()
                item.wait()
        elif isinstance(item, PtyBoard):
            item.vanish()
        else:
            item.close()


@pytest.fixture(params=[False, True], ids=['processes', 'one_process'])
def one_process(request):
    """
    Run the test twice: the five nodes as separate processes, then in one buoy process.

    Every test that starts the five nodes takes it, but for those that kill or time one node
    alone (one process has no such node to kill) and, to keep the suite within its time, the
    pause-and-release, release-from-rest, two-buoy and tank-cast tests, whose paths in one
    process the operator-stop, use_sim_time (a namespace) and emulated-boards cast (compared
    with offline as the tank cast is) tests already run, and the unattended mission (seven
    processes killed at once).
    """
    return request.param


@pytest.fixture
def start_stack(stacks, tmp_path):
    """Return ``start(namespace, **Stack arguments)``: a stack and a probe in ``namespace``."""
    from tether_mpc.stack import Probe
    from tether_mpc.stack import Stack

    def start(namespace, **kwargs):
        stack = Stack(tmp_path / namespace.strip('/'), namespace, **kwargs)
        stacks.append(stack)
        probe = Probe(namespace)
        stacks.append(probe)
        return stack, probe
    return start
