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
Benchmark the running stack: pressure-to-command latency and each node's CPU use.

Usage::

    python benchmarks/ros_latency.py [--rates 10 50 100] [--seconds 20] [--json FILE]
        [--layouts processes one_process]

For each control rate it starts the five nodes (all periods set to the rate) and runs the
tank cast with the identified model, once as five processes and once in one ``buoy`` process
(one executor). A probe node in this process takes each ``pressure``
message's stamp (set by ``sim_plant`` as it publishes) and the arrival of the ``winch/cmd_vel``
that follows it; the difference is the path pressure -> depth_sensor -> dmc_controller ->
probe. CPU is each process's user + system time over the measured window, from /proc, and
their total: the five processes' sum against the one process's.
Sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (always) and a ROS_DOMAIN_ID of its own by default.
"""

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # never onto the network
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TICK = os.sysconf('SC_CLK_TCK')
# How the five nodes run: as separate processes, or in one (the buoy executable).
LAYOUTS = ['processes', 'one_process']


def cpu_seconds(pid):
    """User + system CPU time of a process so far, s."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def measure(rate, seconds, folder, one_process=False):
    """Run the stack at ``rate`` Hz (in one process or five); return latency and CPU figures."""
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import FluidPressure
    from tether_mpc.nodes.qos import COMMAND_QOS
    from tether_mpc.nodes.qos import SENSOR_QOS
    from tether_mpc.stack import Probe
    from tether_mpc.stack import Stack

    period = 1.0 / rate
    sets = [f'dmc_controller.control_period={period!r}',
            f'sim_plant.sample_period={period!r}',
            f'trajectory_publisher.publish_period={period!r}']
    namespace = f'/bench{rate}'
    stack = Stack(folder, namespace, cast=str(ROOT / 'config' / 'casts' / 'tank.yaml'),
                  params=[str(ROOT / 'config' / 'tank.yaml')], sets=sets, start_delay=1.0,
                  one_process=one_process)
    probe = Probe(namespace, 'latency_probe')
    stamps, latencies = [], []

    def on_pressure(message):
        stamps.append(message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec)

    def on_command(message):
        if stamps:
            latencies.append(time.time() - stamps[-1])

    try:
        probe.node.create_subscription(FluidPressure, 'pressure', on_pressure, SENSOR_QOS)
        probe.node.create_subscription(Twist, 'winch/cmd_vel', on_command, COMMAND_QOS)
        probe.spin_until(lambda: len(latencies) > 10, 20.0)
        probe.spin_for(1.0)
        latencies.clear()
        pids = {name: process.pid for name, process in stack.processes.items()}
        start_cpu = {name: cpu_seconds(pid) for name, pid in pids.items()}
        start = time.monotonic()
        probe.spin_for(seconds)
        elapsed = time.monotonic() - start
        cpu = {name: 100.0 * (cpu_seconds(pid) - start_cpu[name]) / elapsed
               for name, pid in pids.items()}
    finally:
        probe.close()
        stack.stop()
    milliseconds = 1e3 * np.array(latencies)
    return {'rate_hz': rate, 'layout': LAYOUTS[one_process], 'commands': int(milliseconds.size),
            'expected_commands': int(seconds * rate),
            'latency_median_ms': float(np.median(milliseconds)),
            'latency_p99_ms': float(np.percentile(milliseconds, 99)),
            'latency_max_ms': float(np.max(milliseconds)),
            'cpu_percent_of_a_core': cpu, 'cpu_total_percent': sum(cpu.values())}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--rates', type=float, nargs='+', default=[10, 50, 100])
    parser.add_argument('--seconds', type=float, default=20.0,
                        help='measured window per rate (the tank cast lasts 28 s)')
    parser.add_argument('--json', help='also write the figures to this file')
    parser.add_argument('--layouts', nargs='+', choices=LAYOUTS, default=LAYOUTS,
                        help='five processes, one process, or both')
    args = parser.parse_args()
    print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} cores')
    results = []
    for rate in args.rates:
        for layout in args.layouts:
            with tempfile.TemporaryDirectory() as folder:
                result = measure(int(rate), args.seconds, folder, LAYOUTS.index(layout) == 1)
            results.append(result)
            report(result)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


def report(result):
    """Print one measurement on one line."""
    cpu = result['cpu_percent_of_a_core']
    print(f'{result["rate_hz"]:>4} Hz, {result["layout"]}: latency median '
          f'{result["latency_median_ms"]:.2f} ms, p99 {result["latency_p99_ms"]:.2f} ms, max '
          f'{result["latency_max_ms"]:.2f} ms ({result["commands"]}/{result["expected_commands"]} '
          f'commands); CPU % of a core: {result["cpu_total_percent"]:.1f} in all ('
          + ', '.join(f'{name} {value:.1f}' for name, value in cpu.items()) + ')', flush=True)


if __name__ == '__main__':
    main()
