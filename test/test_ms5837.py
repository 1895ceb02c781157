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


"""MS5837-30BA conversion against the datasheet's worked example (no ROS)."""

import pytest

from tether_mpc.core.ms5837 import check_prom
from tether_mpc.core.ms5837 import compensate
from tether_mpc.core.ms5837 import crc4
from tether_mpc.core.ms5837 import DepthConverter
from tether_mpc.core.ms5837 import DepthSettings
from tether_mpc.core.ms5837 import SensorError

# Datasheet example calibration C1..C6, with word 0 carrying a matching CRC nibble.
COEFFICIENTS = [34982, 36352, 20328, 22354, 26646, 26146]
D1, D2 = 4958179, 6815414


def prom_with_crc(factory=0x0000):
    words = [factory] + COEFFICIENTS
    return [(crc4(words) << 12) | (factory & 0x0FFF)] + COEFFICIENTS


def test_crc4_is_the_datasheet_algorithm():
    # Hand-traced value for these words; also a flipped bit changes the CRC.
    prom = prom_with_crc(0x0123)
    assert crc4(prom) == prom[0] >> 12
    corrupted = list(prom)
    corrupted[3] ^= 0x0010
    assert crc4(corrupted) != crc4(prom)
    check_prom(prom)


def test_first_order_matches_the_datasheet_example():
    # Datasheet: dT = -5962, TEMP = 1981 (19.81 C), P = 39998 (3999.8 mbar).
    pressure, temperature = compensate(D1, D2, prom_with_crc(), second_order=False)
    assert temperature == pytest.approx(19.81)
    assert pressure == pytest.approx(399980.0)


def test_second_order_below_20c_applies_the_low_temperature_terms():
    # TEMP = 1981 < 2000: Ti = 3 dT^2 / 2^33 = 0, OFFi = 3 * 19^2 / 2 = 541,
    # SENSi = 5 * 19^2 / 8 = 225; OFF2 = 2381323464 - 541, SENS2 = 1145816755 - 225.
    off2, sens2 = 2381323464 - 541, 1145816755 - 225
    expected = (D1 * sens2 // 2 ** 21 - off2) // 2 ** 13
    pressure, temperature = compensate(D1, D2, prom_with_crc())
    assert pressure == pytest.approx(expected * 10.0)
    assert temperature == pytest.approx(19.81)


def test_bad_prom_and_readings_are_refused():
    prom = prom_with_crc()
    with pytest.raises(SensorError, match='CRC mismatch'):
        compensate(D1, D2, [prom[0] ^ 0x1000] + prom[1:])
    with pytest.raises(SensorError, match='7 words'):
        check_prom(prom[:5])
    with pytest.raises(SensorError, match='D1 must be a 24-bit'):
        compensate(0, D2, prom)
    with pytest.raises(SensorError, match='D2 must be a 24-bit'):
        compensate(D1, 2 ** 24, prom)


def test_depth_from_pressure_fresh_and_sea_water():
    sea = DepthConverter()
    assert sea.depth(101325.0 + 1029.0 * 9.80665 * 10.0) == pytest.approx(10.0)
    fresh = DepthConverter(DepthSettings(fluid_density=997.0))
    assert fresh.depth(101325.0 + 9776.23) == pytest.approx(9776.23 / (997.0 * 9.80665))
    assert sea.pressure(sea.depth(150000.0)) == pytest.approx(150000.0)


def test_tare_moves_the_surface_reference():
    converter = DepthConverter()
    converter.tare(100500.0)
    assert converter.depth(100500.0) == 0.0
    with pytest.raises(SensorError, match='plausible'):
        converter.tare(float('nan'))
    with pytest.raises(SensorError, match='finite'):
        converter.depth(float('nan'))


def test_run_time_settings_go_through_retune():
    converter = DepthConverter()
    converter.retune(DepthSettings(fluid_density=997.0, surface_pressure=100000.0))
    assert converter.pascal_per_metre == pytest.approx(997.0 * 9.80665)
    assert converter.depth(100000.0) == 0.0
