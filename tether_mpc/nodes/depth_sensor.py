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
``depth_sensor``: absolute pressure in, depth out.

Subscribes ``pressure`` (sensor_msgs/FluidPressure, Pa); publishes ``depth`` (std_msgs/Float64,
m, positive down) for each reading it accepts, and nothing for the others: a NaN, a reading
outside the sensor's range or a jump faster than the payload can move is refused with a
throttled warning, as is a message with a negative or non-finite ``variance`` or an odd header.
``tare`` (std_msgs/Empty) takes the next ``tare_samples`` readings as the surface, unless the
payload cannot be at the surface (``winch/cable_out`` over ``tare_max_cable_out``, readings
spanning more than ``tare_max_spread``, or a surface more than ``tare_max_change`` from the
current one); every tare is answered on ``command_result``. The start does the same when
``tare_at_start`` is set (no depth is published until then; its surface is not known yet, so
``tare_max_change`` does not apply).
With ``port`` set it reads the MS5837 sensor board over the serial protocol instead (compensated
``PT`` readings, or ``RAW`` D1/D2 compensated here with the board's CRC-checked PROM), publishes
what it reads on ``pressure`` too (for recordings), and reopens a lost or silent port with a
backoff; bad lines, a bad PROM and impossible readings are refused with a warning.
With ``state_dir`` set it keeps ``<state_dir>/depth_sensor.json`` (the surface pressure in use,
Pa, set by the last accepted tare or by hand, and when, UTC) and starts from a stored one
instead of ``tare_at_start``: after a crash the payload may be at depth, where a start tare
would be wrong or refused.
"""

import math
import time

from rclpy.parameter import Parameter
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Empty
from std_msgs.msg import Float64

from .boards import poll_board
from .clock import now_seconds
from .process import run
from .qos import COMMAND_QUEUE_QOS
from .qos import SENSOR_QOS
from .settings_node import SettingsNode
from ..core.ms5837 import check_prom
from ..core.ms5837 import compensate
from ..core.ms5837 import DepthConverter
from ..core.ms5837 import DepthSettings
from ..core.ms5837 import SensorError
from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import SerialSettings
from ..core.node_settings import StateSettings
from ..core.protocol import numbers
from ..core.protocol import ProtocolError
from ..core.restart import stored_tare
from ..core.supervision import PressureCheck
from ..core.supervision import SensorCheckSettings
from ..core.supervision import tare_refusal
from ..core.supervision import Watchdog
from ..io.serial_link import SerialLink
from ..io.state_store import StateFile


# s: the PROM asked for at connect takes a round trip; raw readings before it are expected.
PROM_WAIT = 1.0
# s: readings of the other mode, sent before the board had the MODE asked at connect, are
# dropped without a warning for this long; later they are refused with one.
MODE_WAIT = 1.0
# s: winch/cable_out older than this is not believed (the stepper sends it at least every 0.2 s).
CABLE_OUT_TIMEOUT = 1.0
# A header's frame id longer than this is not a frame name.
MAX_FRAME_ID = 256


class DepthSensorNode(SettingsNode):
    """Pressure to depth, with plausibility checks and surface tare."""

    NAME = 'depth_sensor'
    SETTINGS = NODE_SETTINGS[NAME]

    def __init__(self, **node_options):
        super().__init__(**node_options)
        check = self.settings[SensorCheckSettings]
        self.converter = DepthConverter(self.settings[DepthSettings])
        self.check = PressureCheck(check, self.converter.pascal_per_metre)
        self.silence = Watchdog(check.sensor_timeout)
        restored = self._restore_tare()
        tare_at_start = check.tare_at_start and not restored
        self._tare_readings = [] if tare_at_start else None
        self._tare_requests = 0  # tare commands waiting for the running tare's answer
        self._tare_started = now_seconds(self)
        self._publishing = not tare_at_start  # not before the start tare is done
        self.cable_out = None  # (time, m) last heard on winch/cable_out
        self.depth_pub = self.create_publisher(Float64, 'depth', SENSOR_QOS)
        serial = self.settings[SerialSettings]
        self.link = None
        self.prom = None
        self.prom_asked = -math.inf  # s
        if serial.port:
            self.link = SerialLink(serial.port, serial.baudrate, on_connect=self._on_connect,
                                   silence_timeout=check.sensor_timeout)
            self.pressure_pub = self.create_publisher(FluidPressure, 'pressure', SENSOR_QOS)
            self.create_timer(0.01, self.serve_board)
        else:
            self.create_subscription(FluidPressure, 'pressure', self.on_pressure, SENSOR_QOS)
        # Every tare is kept and answered: a command must not be lost without a word.
        self.create_subscription(Empty, 'tare', self.on_tare, COMMAND_QUEUE_QOS)
        self.create_subscription(Float64, 'winch/cable_out', self.on_cable_out, SENSOR_QOS)
        self.create_timer(0.1, self.watch_silence)
        self.started = now_seconds(self)
        self.get_logger().info(
            f'depth from pressure at {self.converter.pascal_per_metre:.1f} Pa/m, surface '
            f'{self.converter.surface_pressure:.0f} Pa'
            + ('; taring at start' if tare_at_start else ''))

    def _restore_tare(self):
        """Take the surface pressure kept in state_dir; return whether one was taken."""
        self.state_file = StateFile(self.settings[StateSettings].state_dir, self.NAME)
        state, problem = self.state_file.read()
        if state is None:
            if problem is not None:
                self.get_logger().warning(f'state: {problem}; starting as on a first start')
            return False
        spec = DepthSettings.specs()['surface_pressure'][1]
        low, high = spec.low, spec.high
        try:
            surface, utc = stored_tare(state, low, high)
        except ValueError as error:
            self.get_logger().warning(f'state: stored tare refused ({error}); starting as on a '
                                      'first start')
            return False
        self.converter.tare(surface)
        self.set_parameters([Parameter('surface_pressure', Parameter.Type.DOUBLE, surface)])
        self.get_logger().info(f'state: surface pressure {surface:.1f} Pa from the tare kept '
                               f'{time.time() - utc:.0f} s ago (used instead of a start tare)')
        return True

    def _keep_tare(self):
        """Write the surface pressure in use to state_dir (a tare, or one set by hand)."""
        error = self.state_file.write({'surface_pressure': self.converter.surface_pressure,
                                       'utc': time.time()})
        if error is not None:
            self.warnings.warn('state', f'tare not kept: {error}')

    def apply_settings(self, changed):
        if DepthSettings in changed:
            before = self.converter.surface_pressure
            self.converter.retune(changed[DepthSettings])
            self.check.retune(self.check.settings, self.converter.pascal_per_metre)
            if self.converter.surface_pressure != before:
                self._keep_tare()
        if SensorCheckSettings in changed:
            self.check.retune(changed[SensorCheckSettings])
            self.silence.retune(changed[SensorCheckSettings].sensor_timeout)

    def on_tare(self, _message):
        self._tare_requests += 1
        if self._tare_readings is not None:
            return  # joins the tare under way, and gets its answer
        self.get_logger().info('tare requested: averaging the next '
                               f'{self.settings[SensorCheckSettings].tare_samples} readings')
        self._tare_readings = []
        self._tare_started = now_seconds(self)

    def on_cable_out(self, message):
        if math.isfinite(message.data):
            self.cable_out = (now_seconds(self), message.data)
        else:
            self.warnings.warn('cable_out', f'winch/cable_out {message.data!r} refused: not '
                               'a finite number')

    def _answer_tare(self, accepted, reason='', **fields):
        for _ in range(self._tare_requests):
            self.report_command('tare', accepted, reason, **fields)
        self._tare_requests = 0

    def _on_connect(self, link):
        output = self.settings[SensorCheckSettings].sensor_output
        link.send('MODE', output.upper())
        self.mode_asked = now_seconds(self)
        self.prom = None
        self.prom_pending = False  # a PROM is taken only in answer to our PROM?
        if output == 'raw':
            self._ask_prom(link)
        self.check.reset()
        self.get_logger().info(f'sensor board connected on {link.url} ({output} readings)')

    def serve_board(self):
        for message in poll_board(self, self.link, 'sensor board'):
            try:
                pressure = self._board_pressure(message)
            except (ProtocolError, SensorError) as error:
                # One throttle per known verb: a bad RAW stream must not hide a bad PROM.
                kind = message.verb if message.verb in ('PT', 'RAW', 'PROM', 'ERR') else 'board'
                self.warnings.warn(f'board {kind}', f'sensor board: {error}')
                continue
            if pressure is not None:
                stamped = FluidPressure(fluid_pressure=pressure)
                stamped.header.stamp = self.get_clock().now().to_msg()
                self.pressure_pub.publish(stamped)
                self.take_pressure(now_seconds(self), pressure)

    def _ask_prom(self, link):
        link.send('PROM?')
        self.prom_asked = now_seconds(self)
        self.prom_pending = True

    def _board_pressure(self, message):
        """Return the pressure (Pa) a board message carries, or None; raise on a bad one."""
        output = self.settings[SensorCheckSettings].sensor_output
        if message.verb in ('PT', 'RAW') and message.verb != output.upper():
            if now_seconds(self) - self.mode_asked < MODE_WAIT:
                return None  # sent before the board had our MODE
            raise SensorError(f'{message.verb} reading refused: the board was asked for '
                              f'{output} readings (MODE,{output.upper()})')
        if message.verb == 'PT':
            return numbers(message, 2)[0]
        if message.verb == 'RAW':
            if self.prom is None:
                now = now_seconds(self)
                if now - self.prom_asked < PROM_WAIT:
                    return None  # the PROM is on its way
                self._ask_prom(self.link)
                raise SensorError(f'no valid PROM within {PROM_WAIT:g} s of asking: asked '
                                  'again; raw readings are dropped until it comes')
            d1, d2 = numbers(message, 2, int)
            return compensate(d1, d2, self.prom)[0]
        if message.verb == 'PROM':
            if not self.prom_pending:
                raise SensorError('PROM refused: not asked for' + (
                    ' (pt readings use none)' if output == 'pt' else ''))
            self.prom_pending = False
            prom = numbers(message, len(message.fields), int)
            check_prom(prom)
            self.prom = prom
            return None
        if message.verb == 'ERR':
            raise SensorError(f'the board refused a line: {",".join(message.fields)}')
        raise ProtocolError(f'unexpected {message.verb} from the sensor board')

    def on_pressure(self, message):
        variance = message.variance
        if not (math.isfinite(variance) and variance >= 0.0):
            self.warnings.warn('variance', f'reading refused: variance {variance!r} Pa^2 is not '
                               'a finite number >= 0')
            return
        header = message.header
        if header.stamp.nanosec >= 1_000_000_000 or len(header.frame_id) > MAX_FRAME_ID:
            self.warnings.warn('header', 'reading refused: malformed header (stamp nanosec '
                               f'{header.stamp.nanosec}, frame id {header.frame_id[:40]!r})')
            return
        self.take_pressure(now_seconds(self), message.fluid_pressure)

    def take_pressure(self, now, pressure):
        """Check one reading; publish its depth if it is taken."""
        refusal = self.check.check(now, pressure)
        if refusal is not None:
            self.warnings.warn(refusal[0], f'reading refused: {refusal[1]}')
            return
        self.silence.feed(now)
        if self._tare_readings is not None and self._take_tare_reading(pressure):
            return
        self.depth_pub.publish(Float64(data=self.converter.depth(pressure)))

    def _take_tare_reading(self, pressure):
        """Collect one tare reading; return True while depth must not be published yet."""
        self._tare_readings.append(pressure)
        if len(self._tare_readings) < self.settings[SensorCheckSettings].tare_samples:
            return not self._publishing
        readings, self._tare_readings = self._tare_readings, None
        surface = sum(readings) / len(readings)
        at_start = not self._publishing
        self._publishing = True
        try:
            refusal = tare_refusal(self.settings[SensorCheckSettings], readings,
                                   self.converter.surface_pressure,
                                   self.converter.pascal_per_metre, self._cable_out(),
                                   check_change=not at_start)
            if refusal is not None:
                raise SensorError(refusal)
            self.converter.tare(surface)
        except SensorError as error:
            self.get_logger().error(f'tare refused: {error}; keeping the surface at '
                                    f'{self.converter.surface_pressure:.0f} Pa')
            self._answer_tare(False, str(error), surface_pressure=self.converter.surface_pressure)
            return False
        self.check.reset()
        # Keep the parameter true to what is used.
        self.set_parameters([Parameter('surface_pressure', Parameter.Type.DOUBLE, surface)])
        self.get_logger().info(f'tared: surface pressure {surface:.1f} Pa')
        self._keep_tare()
        self._answer_tare(True, surface_pressure=surface)
        return False

    def _cable_out(self):
        """Return the cable out, m, None if never heard; raise SensorError if it is stale."""
        if self.cable_out is None:
            return None  # no winch (a bench sensor, a replay): only the pressure rules apply
        then, cable_out = self.cable_out
        if now_seconds(self) - then > CABLE_OUT_TIMEOUT:
            raise SensorError(f'winch/cable_out last heard {now_seconds(self) - then:.1f} s '
                              'ago: cannot tell the payload is at the surface')
        return cable_out

    def stop_safely(self):
        if self.link is not None:
            self.link.close()

    def watch_silence(self):
        now = now_seconds(self)
        if self.silence.expired(now) and now - self.started > self.silence.timeout:
            age = self.silence.age(now)
            what = 'yet' if age == float('inf') else f'for {age:.1f} s'
            self.warnings.warn('silent', f'no valid pressure reading {what}: depth is not '
                               'being published')
            if self._tare_requests and now - self._tare_started > self.silence.timeout:
                self._answer_tare(False, f'no valid pressure reading {what}: nothing to tare on')
                if self._publishing:
                    self._tare_readings = None


def main(args=None):
    """Entry point of ``ros2 run tether_mpc depth_sensor``."""
    return run(DepthSensorNode, args)
