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
One serial link to a board (pyserial), that survives the port going away and coming back.

:meth:`SerialLink.poll` opens the port when it is due (a device path or any pyserial URL),
reads what has arrived and returns the decoded messages and the faults (bad lines, a lost
port, a silent board); a lost port is retried with a backoff doubling from 0.2 s to 5 s. Every
(re)connection calls ``on_connect`` first, which the drivers use to command a stop.
"""

import time

import serial

from ..core.protocol import decode
from ..core.protocol import encode
from ..core.protocol import LineSplitter
from ..core.protocol import ProtocolError
from ..core.protocol import Sequence


class SerialLink:
    """
    A board on a serial port.

    Parameters
    ----------
    url : str
        Device path (``/dev/ttyUSB0``) or pyserial URL (``socket://host:port``).
    baudrate : int
    on_connect : callable, optional
        ``on_connect(link)`` right after each (re)connection.
    silence_timeout : float
        A connected board that sends nothing for this long (s) is reported silent and the
        port is reopened.
    clock : callable
        Monotonic time in seconds.

    """

    def __init__(self, url, baudrate=115200, on_connect=None, silence_timeout=1.0,
                 clock=time.monotonic):
        self.url = url
        self.baudrate = int(baudrate)
        self.on_connect = on_connect
        self.silence_timeout = float(silence_timeout)
        self.clock = clock
        self.port = None
        self.sequence = Sequence()
        self._splitter = LineSplitter()
        self._retry_at = 0.0
        self._backoff = 0.2
        self._heard = 0.0
        self.connections = 0

    @property
    def connected(self):
        """Whether the port is open."""
        return self.port is not None

    def _open(self, now):
        try:
            self.port = serial.serial_for_url(self.url, baudrate=self.baudrate, timeout=0,
                                              write_timeout=0.2)
        except (serial.SerialException, OSError, ValueError) as error:
            self._retry_at = now + self._backoff
            self._backoff = min(2.0 * self._backoff, 5.0)
            return f'cannot open {self.url}: {error}; retrying in {self._backoff / 2:g} s'
        self._backoff = 0.2
        self._heard = now
        self._splitter = LineSplitter()
        self.connections += 1
        if self.on_connect is not None:
            self.on_connect(self)
        return None

    def _lose(self, now, why):
        if self.port is not None:
            try:
                self.port.close()
            except (serial.SerialException, OSError):
                pass
        self.port = None
        self._retry_at = now + self._backoff
        return why

    def poll(self):
        """
        Service the link once.

        Returns
        -------
        tuple
            ``(messages, faults)``: decoded :class:`~tether_mpc.core.protocol.Message` s and
            ``(kind, text)`` pairs; kinds are ``'port'``, ``'line'`` and ``'silent'``.

        """
        now = self.clock()
        messages, faults = [], []
        if self.port is None:
            if now < self._retry_at:
                return messages, faults
            why = self._open(now)
            if why:
                return messages, [('port', why)]
        try:
            data = self.port.read(4096)
        except (serial.SerialException, OSError) as error:
            return messages, [('port', self._lose(now, f'{self.url} lost: {error}'))]
        if data:
            self._heard = now
        for line in self._splitter.feed(data):
            try:
                messages.append(decode(line))
            except ProtocolError as error:
                faults.append(('line', f'{self.url}: {error}'))
        if self._splitter.dropped:
            faults.append(('line', f'{self.url}: {self._splitter.dropped} overlong line(s) '
                                   'dropped'))
            self._splitter.dropped = 0
        if now - self._heard > self.silence_timeout:
            faults.append(('silent', self._lose(
                now, f'{self.url}: the board has sent nothing for {now - self._heard:.1f} s')))
        return messages, faults

    def send(self, verb, *fields):
        """Send one message; return False (and drop the port) if it cannot be written."""
        if self.port is None:
            return False
        try:
            self.port.write(encode(self.sequence.advance(), verb, *fields))
        except (serial.SerialException, OSError):
            self._lose(self.clock(), 'write failed')
            return False
        return True

    def close(self):
        """Close the port."""
        self._lose(self.clock(), 'closed')
