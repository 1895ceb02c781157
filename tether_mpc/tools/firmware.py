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
The boards' real firmware under simavr, with the core plant behind its pins.

Usage::

    python -m tether_mpc.tools.firmware --stepper PATH --sensor PATH [--params P.yaml]...
        [--set NODE.PARAM=VALUE]... [--elf ELF] [--harness BINARY]

The firmware ELF (``firmware/tether_board``, built for the Mega 2560 with both roles by
``scripts/build_firmware.sh``) runs in ``tether_harness`` (``firmware/harness``), paced to real
time: the stepper role's UART on a pseudo-terminal linked at the ``--stepper`` PATH, the
sensor role's at ``--sensor``, as ``tools.emulator`` links its boards. The step pulses the
firmware gives on its STEP pin (with DIR, while ENA energises the driver) move the core plant
with the ``sim_plant`` parameters; the plant's depth, as pressure, is what the MS5837 modelled
on the firmware's I2C bus converts next (raw D1/D2 for the board's PROM). SIGUSR2 catches the
payload fast (the drum turns, the depth stays) or frees it again; SIGUSR1 unplugs the stepper
UART's port for 1.5 s (its pseudo-terminal closed, then a new one linked), as the emulator's.
The log says, in the simulated CPU's time, when a port was unplugged and came back, the first
line the host sent after it came back, and each time the driver was energised or released.
"""

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

from .emulator import PROM
from .emulator import raw_for
from ..core.ms5837 import DepthConverter
from ..core.ms5837 import DepthSettings
from ..core.node_settings import PlantNodeSettings
from ..core.plant import PlantSettings
from ..core.plant import WinchPlant
from ..core.sea import SeaSettings
from ..core.settings import SettingsError
from ..core.settings import WinchLimits
from ..io.params import collect_parameters
from ..io.params import node_settings

ROOT = Path(__file__).resolve().parents[2]
ELF = ROOT / 'firmware' / 'tether_board' / 'build-mega-both' / 'tether_board.elf'
HARNESS = ROOT / 'firmware' / 'harness' / 'tether_harness'
BUILD = ROOT / 'scripts' / 'build_firmware.sh'
CPU_HZ = 16e6   # the Mega's clock: the harness's event times are its cycles
PERIOD = 0.01   # s between plant steps


class FirmwareError(RuntimeError):
    """The firmware or its harness cannot be built or started."""


def build(role='both'):
    """Build the firmware (``role``) and the harness when needed; return the ELF's path."""
    if not BUILD.exists():
        raise FirmwareError(f'no {BUILD}: the firmware is built from a source checkout')
    run = subprocess.run([str(BUILD), '--quiet', '--role', role], capture_output=True,
                         text=True)
    if run.returncode != 0:
        raise FirmwareError(f'{BUILD.name} failed: {(run.stderr or run.stdout).strip()[-600:]}')
    return ELF.parents[1] / f'build-mega-{role}' / 'tether_board.elf'


class Harness:
    """
    The firmware ELF run by ``tether_harness``; its pin events and received lines collected.

    Parameters
    ----------
    elf : path
        The firmware.
    uart0, uart1 : path, optional
        Where to link each UART's pseudo-terminal.
    prom : sequence of int
        The modelled MS5837's PROM (C0..C6).
    absent : bool
        Start with no sensor on the I2C bus (no ACK).
    record : bool
        Keep every event (tests); otherwise only the counters.

    """

    def __init__(self, elf, uart0=None, uart1=None, prom=PROM, absent=False, record=True,
                 harness=HARNESS):
        if not Path(harness).exists():
            raise FirmwareError(f'no harness {harness}: run scripts/build_firmware.sh')
        command = [str(harness), str(elf), '--prom', ','.join(str(w) for w in prom)]
        for name, link in (('--uart0', uart0), ('--uart1', uart1)):
            if link is not None:
                command += [name, str(link)]
        if absent:
            command.append('--absent')
        self.record = record
        self.lock = threading.Lock()
        self.steps = []          # (time s, +1/-1, enabled) of each STEP rising edge
        self.dir_changes = []    # (time s, level)
        self.ena_changes = []    # (time s, level: 1 released)
        self.received = []       # (uart, time s, line) the host's lines reaching the UARTs
        self.behind = []         # (time s, ms) the simulation fell behind real time
        self.plugs = []          # (uart, time s, plugged) the ports unplugged and back
        # What a bench log says even without ``record``: (time s, text) of each port
        # unplugged and back, the first line the host sent after a port came back, and each
        # change of ENA; taken (and emptied) by :meth:`take_notes`.
        self.notes = []
        self._replugged = set()  # the UARTs back whose host has sent no line yet
        self.dir = 0
        self.ena = 1
        self.net_steps = 0       # signed, the pulses given while the driver was energised
        self.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, bufsize=1)
        first = self.process.stdout.readline().strip()
        if first != 'READY':
            self.process.kill()
            raise FirmwareError(f'the harness did not start: {first} '
                                f'{self.process.stderr.read()[-400:]}')
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            kind, _, rest = line.rstrip('\n').partition(' ')
            with self.lock:
                if kind == 'S':
                    enabled = self.ena == 0
                    sign = 1 if self.dir else -1
                    if enabled:
                        self.net_steps += sign
                    if self.record:
                        self.steps.append((int(rest) / CPU_HZ, sign, enabled))
                elif kind in ('D', 'E'):
                    cycle, level = rest.split()
                    if kind == 'D':
                        self.dir = int(level)
                    else:
                        if int(level) != self.ena:
                            self.notes.append((int(cycle) / CPU_HZ, 'stepper driver ' + (
                                'released (ENA high)' if int(level) else 'energised (ENA low)')))
                        self.ena = int(level)
                    if self.record:
                        (self.dir_changes if kind == 'D' else self.ena_changes).append(
                            (int(cycle) / CPU_HZ, int(level)))
                elif kind == 'L':
                    uart, cycle, text = (rest.split(' ', 2) + [''])[:3]
                    if uart in self._replugged:
                        self._replugged.discard(uart)
                        self.notes.append((int(cycle) / CPU_HZ, f'UART{uart}: the first line '
                                                                f'after it came back: {text}'))
                    if self.record:
                        self.received.append((uart, int(cycle) / CPU_HZ, text))
                elif kind == 'P':
                    uart, cycle, plugged = rest.split()
                    self.plugs.append((uart, int(cycle) / CPU_HZ, plugged == '1'))
                    if plugged == '1':
                        self._replugged.add(uart)
                    self.notes.append((int(cycle) / CPU_HZ, f'UART{uart} ' + (
                        'plugged back in (a new pseudo-terminal)' if plugged == '1'
                        else 'unplugged (its pseudo-terminal closed)')))
                elif kind == 'B':
                    cycle, ms = rest.split()
                    self.behind.append((int(cycle) / CPU_HZ, float(ms)))

    def command(self, text):
        """Send one command line to the harness (``V d1 d2``, ``A 0|1``, ``C words``)."""
        try:
            self.process.stdin.write(text + '\n')
            self.process.stdin.flush()
        except (BrokenPipeError, ValueError):
            pass

    def set_raw(self, d1, d2):
        """Set the raw readings the modelled sensor's next conversions give."""
        self.command(f'V {int(d1)} {int(d2)}')

    def set_present(self, present):
        """Put the sensor on the bus (it ACKs) or take it off."""
        self.command(f'A {1 if present else 0}')

    def set_prom(self, words):
        """Give the modelled sensor another PROM (read at the firmware's next reset)."""
        self.command('C ' + ' '.join(str(int(w)) for w in words))

    def unplug(self, uart, seconds):
        """Unplug UART ``uart`` (0 or 1) for ``seconds``: its pty closed, then a new one."""
        self.command(f'U {int(uart)} {float(seconds)}')

    def take_notes(self):
        """Return the notes (``(time s, text)``) since the last call."""
        with self.lock:
            notes, self.notes = self.notes, []
        return notes

    def take_steps(self):
        """Return the net pulses since the last call (driver energised only)."""
        with self.lock:
            steps, self.net_steps = self.net_steps, 0
        return steps

    @property
    def alive(self):
        """Whether the harness still runs."""
        return self.process.poll() is None

    def close(self):
        """End the harness (its links go with it)."""
        if self.process.poll() is None:
            try:
                self.process.stdin.close()
            except (BrokenPipeError, OSError):
                pass
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._reader.join(2.0)


class _Pulses:
    """The plant's motor when the firmware drives it: the pulses given are what turned it."""

    def __init__(self):
        self.rate = 0.0

    def step(self, rate, dt):
        """Return ``rate`` as it is (the firmware already clamped and ramped it)."""
        self.rate = rate
        return rate

    def stop(self):
        """Stop (the plant's own use)."""
        self.rate = 0.0


class FirmwareBoards:
    """
    The firmware (both roles) and the plant its pulses move, stepped every :data:`PERIOD`.

    Faster than sim_plant's sample period: the modelled sensor converts whenever the firmware
    asks (about every 18 ms), so its depth must be no staler than a real one's.
    """

    def __init__(self, parameters, stepper_link, sensor_link, elf=ELF, harness=HARNESS):
        plant_settings = node_settings(parameters, 'sim_plant')
        self.period = min(PERIOD, plant_settings[PlantNodeSettings].sample_period)
        self.plant = WinchPlant(plant_settings[PlantSettings], plant_settings[WinchLimits],
                                self.period, plant_settings[SeaSettings])
        # No second limiter: a count of pulses over 10 ms (1500 Hz: 15 +- 1) is no rate to
        # clamp or ramp again, and every pulse the firmware gave moved the drum.
        self.plant.motor = _Pulses()
        self.water = DepthConverter(plant_settings[DepthSettings])
        self.harness = Harness(elf, stepper_link, sensor_link, record=False, harness=harness)
        self.harness.set_raw(*raw_for(self.water.pressure(self.plant.step(0.0, self.period))))

    def step(self, dt):
        """Move the plant by the pulses of the last ``dt`` s; give the sensor its new depth."""
        rate = self.harness.take_steps() / dt
        measured = self.plant.step(rate, dt)
        self.harness.set_raw(*raw_for(self.water.pressure(measured)))

    def run(self, stop, faults=()):
        """Step on time until ``stop()`` is true (or the harness ends)."""
        last = time.monotonic()
        next_at = last + self.period
        while not stop() and self.harness.alive:
            while faults:
                if faults.pop(0) == 'unplug':
                    self.harness.unplug(0, 1.5)
                    print('fault: stepper UART unplugged for 1.5 s', flush=True)
                    continue
                self.plant.held = not self.plant.held
                print(f'fault: payload {"held fast" if self.plant.held else "free"}',
                      flush=True)
            for at, text in self.harness.take_notes():
                print(f'{at:.3f} s (board time): {text}', flush=True)
            time.sleep(max(0.0, next_at - time.monotonic()))
            now = time.monotonic()
            self.step(now - last)
            last = now
            next_at += self.period
            if next_at < now:  # fell behind: no burst of catching-up steps
                next_at = now + self.period
        for at, ms in self.harness.behind:
            print(f'warning: the simulation fell {ms:.0f} ms behind real time at {at:.1f} s',
                  flush=True)

    def close(self):
        self.harness.close()


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.firmware',
                                     description="Run the boards' firmware under simavr.")
    parser.add_argument('--stepper', required=True, help='link path for the stepper UART')
    parser.add_argument('--sensor', required=True, help='link path for the sensor UART')
    parser.add_argument('--params', action='append', default=[])
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    parser.add_argument('--elf', default=str(ELF), help='the firmware (both roles)')
    parser.add_argument('--harness', default=str(HARNESS))
    args = parser.parse_args(argv)
    try:
        boards = FirmwareBoards(collect_parameters(args.params, args.set), args.stepper,
                                args.sensor, args.elf, args.harness)
    except (SettingsError, OSError, FirmwareError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    stopping = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stopping.append(True))
    faults = []
    signal.signal(signal.SIGUSR1, lambda *_: faults.append('unplug'))
    signal.signal(signal.SIGUSR2, lambda *_: faults.append('hold'))
    print(f'firmware {args.elf} under simavr: stepper UART on {args.stepper}, sensor UART on '
          f'{args.sensor}', flush=True)
    parent = os.getppid() if os.environ.get('TETHER_EXIT_WITH_PARENT') == '1' else None
    try:
        boards.run(lambda: bool(stopping) or (parent is not None and os.getppid() != parent),
                   faults)
    finally:
        boards.close()
    return 0 if not boards.harness.process.returncode else 1


if __name__ == '__main__':
    sys.exit(main())
