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
Firmware emulator: the stepper board and the MS5837 sensor board, on pseudo-terminals.

Usage::

    python -m tether_mpc.tools.emulator --stepper PATH --sensor PATH [--params P.yaml]...
        [--set NODE.PARAM=VALUE]... [--mode pt|raw]

Each board speaks the line protocol (``docs/serial_protocol.md``) on a pseudo-terminal whose
slave end is linked at PATH, so ``stepper_pfm -p port:=PATH`` and ``depth_sensor -p
port:=PATH`` run through their real serial code. Behind them is the core plant with the
``sim_plant`` parameters: pulse rates from the stepper board drive it, the sensor board reports
its depth as pressure (compensated, or raw D1/D2 with the PROM). Like real firmware the stepper
board stops the motor when the host has sent nothing valid for 0.5 s.

Faults for tests: SIGUSR1 unplugs the stepper board's port for 1.5 s; SIGUSR2 catches the
payload fast (the drum turns, the depth stays) or frees it again.
"""

import argparse
import math
import os
from pathlib import Path
import signal
import sys
import time
import tty

from ..core.ms5837 import compensate
from ..core.ms5837 import crc4
from ..core.ms5837 import DepthConverter
from ..core.ms5837 import DepthSettings
from ..core.node_settings import PlantNodeSettings
from ..core.plant import PlantSettings
from ..core.plant import WinchPlant
from ..core.protocol import decode
from ..core.protocol import encode
from ..core.protocol import LineSplitter
from ..core.protocol import numbers
from ..core.protocol import ProtocolError
from ..core.protocol import Sequence
from ..core.sea import SeaSettings
from ..core.settings import SettingsError
from ..core.settings import WinchLimits
from ..io.params import collect_parameters
from ..io.params import node_settings

BOARD_WATCHDOG = 0.5   # s without a valid host line before the stepper board stops
STATE_PERIOD = 0.1     # s between unsolicited STATE reports
# The datasheet's example calibration, with a valid CRC nibble in word 0.
COEFFICIENTS = [34982, 36352, 20328, 22354, 26646, 26146]
PROM = [crc4([0] + COEFFICIENTS) << 12] + COEFFICIENTS


class PtyBoard:
    """A board on a pseudo-terminal whose slave end is linked at ``link``."""

    def __init__(self, link, clock=time.monotonic):
        self.link = Path(link)
        self.clock = clock
        self.sequence = Sequence()
        self.master = self.slave = None
        self.silent = False     # tests: a board that stops answering
        self.bad_lines = 0
        self.connect()

    def connect(self):
        """Create the pseudo-terminal and (re)point the link at it."""
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self._splitter = LineSplitter()
        temporary = self.link.with_name(self.link.name + '.tmp')
        temporary.unlink(missing_ok=True)
        temporary.symlink_to(os.ttyname(self.slave))
        temporary.replace(self.link)

    def vanish(self):
        """Make the port disappear (unplugged): the link goes and the host's reads fail."""
        self.link.unlink(missing_ok=True)
        for fd in (self.master, self.slave):
            if fd is not None:
                os.close(fd)
        self.master = self.slave = None

    @property
    def present(self):
        """Return whether the port exists."""
        return self.master is not None

    def poll(self):
        """Read and handle what the host sent."""
        if self.master is None:
            return
        try:
            data = os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return
        for line in self._splitter.feed(data):
            try:
                self.handle(decode(line))
            except ProtocolError as error:
                self.bad_lines += 1
                self.reply('ERR', str(error).replace(',', ';')[:80])

    def reply(self, verb, *fields):
        """Send one line to the host (unless silent or gone)."""
        if self.master is None or self.silent:
            return
        try:
            os.write(self.master, encode(self.sequence.advance(), verb, *fields))
        except (BlockingIOError, OSError):
            pass  # nobody reading: a real UART would drop it too

    def handle(self, message):
        """Act on one valid message from the host."""
        raise NotImplementedError


class StepperBoard(PtyBoard):
    """Takes RATE / STOP / PING; reports STATE (applied rate, steps, flag)."""

    def __init__(self, link, limits, clock=time.monotonic):
        self.limits = limits
        self.rate = 0.0
        self.steps = 0.0
        self.flag = 'OK'
        self._valid_at = -math.inf
        self._reported_at = -math.inf
        super().__init__(link, clock)

    def handle(self, message):
        now = self.clock()
        if message.verb == 'RATE':
            (rate,) = numbers(message, 1)
            if not math.isfinite(rate):
                raise ProtocolError('RATE must be finite')
            limit = self.limits.max_pulse_rate
            self.rate = min(max(rate, -limit), limit)
        elif message.verb == 'STOP':
            self.rate = 0.0
        elif message.verb != 'PING':
            raise ProtocolError(f'unknown command {message.verb}')
        self._valid_at = now
        self.flag = 'OK'
        self.report(now)

    def report(self, now):
        self._reported_at = now
        self.reply('STATE', float(self.rate), int(self.steps), self.flag)

    def advance(self, dt):
        """Run the motor for ``dt`` s; return the rate it ran at (Hz)."""
        now = self.clock()
        if self.rate and now - self._valid_at > BOARD_WATCHDOG:
            self.rate, self.flag = 0.0, 'WDOG'
        self.steps += self.rate * dt
        if now - self._reported_at >= STATE_PERIOD:
            self.report(now)
        return self.rate if self.present else 0.0


class SensorBoard(PtyBoard):
    """Streams PT (Pa, degC) or RAW (D1, D2) readings; answers PROM? and MODE."""

    def __init__(self, link, mode='pt', clock=time.monotonic):
        self.mode = mode
        self.temperature = 20.0
        super().__init__(link, clock)

    def handle(self, message):
        if message.verb == 'MODE':
            if message.fields not in (('PT',), ('RAW',)):
                raise ProtocolError('MODE must be PT or RAW')
            self.mode = message.fields[0].lower()
        elif message.verb == 'PROM?':
            self.reply('PROM', *PROM)
        else:
            raise ProtocolError(f'unknown command {message.verb}')

    def emit(self, pressure):
        """Send one reading of ``pressure`` (Pa)."""
        if self.mode == 'pt':
            self.reply('PT', round(pressure, 1), self.temperature)
        else:
            self.reply('RAW', *raw_for(pressure))


def raw_for(pressure):
    """Return raw ``(D1, D2)`` the sensor with :data:`PROM` gives at ``pressure`` Pa, 20 degC."""
    d2 = COEFFICIENTS[4] * 2 ** 8  # dT = 0: TEMP is exactly 20.00 degC
    low, high = 1, 2 ** 24 - 1
    while low < high:  # compensate() is monotonic in D1
        middle = (low + high) // 2
        if compensate(middle, d2, PROM)[0] < pressure:
            low = middle + 1
        else:
            high = middle
    return low, d2


class Emulator:
    """Both boards and the plant behind them, stepped every ``sample_period``."""

    def __init__(self, parameters, stepper_link, sensor_link, mode='pt'):
        plant_settings = node_settings(parameters, 'sim_plant')
        self.period = plant_settings[PlantNodeSettings].sample_period
        self.plant = WinchPlant(plant_settings[PlantSettings], plant_settings[WinchLimits],
                                self.period, plant_settings[SeaSettings])
        self.water = DepthConverter(plant_settings[DepthSettings])
        self.stepper = StepperBoard(stepper_link, plant_settings[WinchLimits])
        self.sensor = SensorBoard(sensor_link, mode)

    def step(self):
        """Serve both boards, run the plant one period, send the sensor's reading."""
        self.stepper.poll()
        self.sensor.poll()
        measured = self.plant.step(self.stepper.advance(self.period), self.period)
        self.sensor.emit(self.water.pressure(measured))

    def run(self, stop, faults=()):
        """Step on time until ``stop()`` is true, injecting the ``faults`` that arrive."""
        next_at = time.monotonic()
        replug_at = None
        while not stop():
            while faults:
                fault = faults.pop(0)
                if fault == 'unplug' and self.stepper.present:
                    self.stepper.vanish()
                    replug_at = time.monotonic() + 1.5
                    print('fault: stepper board unplugged for 1.5 s', flush=True)
                elif fault == 'hold':
                    self.plant.held = not self.plant.held
                    print(f'fault: payload {"held fast" if self.plant.held else "free"}',
                          flush=True)
            if replug_at is not None and time.monotonic() >= replug_at:
                self.stepper.connect()
                replug_at = None
                print('fault: stepper board plugged back in', flush=True)
            self.stepper.poll()
            self.sensor.poll()
            if time.monotonic() >= next_at:
                self.step()
                next_at += self.period
            time.sleep(0.002)

    def close(self):
        self.stepper.vanish()
        self.sensor.vanish()


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.emulator',
                                     description='Emulate the stepper and sensor boards.')
    parser.add_argument('--stepper', required=True, help='link path for the stepper board')
    parser.add_argument('--sensor', required=True, help='link path for the sensor board')
    parser.add_argument('--params', action='append', default=[])
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    parser.add_argument('--mode', choices=('pt', 'raw'), default='pt',
                        help='sensor board output at start (the host may change it)')
    args = parser.parse_args(argv)
    try:
        emulator = Emulator(collect_parameters(args.params, args.set), args.stepper,
                            args.sensor, args.mode)
    except (SettingsError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    stopping = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stopping.append(True))
    faults = []
    signal.signal(signal.SIGUSR1, lambda *_: faults.append('unplug'))
    signal.signal(signal.SIGUSR2, lambda *_: faults.append('hold'))
    print(f'stepper board on {args.stepper}, sensor board on {args.sensor}', flush=True)
    # Like the nodes, the boards go when the script that started them has gone.
    parent = os.getppid() if os.environ.get('TETHER_EXIT_WITH_PARENT') == '1' else None
    try:
        emulator.run(lambda: bool(stopping) or (parent is not None and os.getppid() != parent),
                     faults)
    finally:
        emulator.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
