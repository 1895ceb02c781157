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

"""Sensor plausibility, tare checks, watchdogs and drum geometry (no ROS)."""

import math

import pytest
from tether_mpc.core.settings import SettingsError
from tether_mpc.core.settings import WinchLimits
from tether_mpc.core.supervision import PressureCheck
from tether_mpc.core.supervision import SensorCheckSettings
from tether_mpc.core.supervision import StepperSettings
from tether_mpc.core.supervision import Watchdog

RHO_G = 1029.0 * 9.80665
SURFACE = 101325.0


def pressure(depth):
    return SURFACE + depth * RHO_G


def test_pressure_check_refuses_nan_out_of_range_and_glitches_but_believes_a_real_jump():
    check = PressureCheck(SensorCheckSettings(), RHO_G)
    assert check.check(0.00, pressure(1.0)) is None
    assert check.check(0.05, math.nan)[0] == 'not finite'
    assert 'outside the sensor range' in check.check(0.10, 1000.0)[1]
    assert check.check(0.10, 5.0e6)[0] == 'out of range'
    assert check.check(0.10, pressure(1.05)) is None  # 5 cm in 0.1 s: possible
    # A one-sample spike of 2 m is refused, and the next good reading is taken.
    assert 'depth jumped +1.950 m' in check.check(0.15, pressure(3.0))[1]
    assert check.check(0.20, pressure(1.06)) is None
    # A step that stays is believed on the third reading in a row.
    assert check.check(0.25, pressure(4.0)) is not None
    assert check.check(0.30, pressure(4.0)) is not None
    assert check.check(0.35, pressure(4.0)) is None
    assert check.check(0.40, pressure(4.01)) is None


def test_pressure_check_settings_are_validated():
    with pytest.raises(SettingsError, match='min_pressure'):
        SensorCheckSettings(min_pressure=200000.0, max_pressure=150000.0)
    with pytest.raises(SettingsError, match='jump_confirm_samples'):
        SensorCheckSettings(jump_confirm_samples=0)


def test_watchdog_expires_after_its_timeout_and_when_never_fed():
    watchdog = Watchdog(0.25)
    assert watchdog.expired(0.0) and watchdog.age(0.0) == math.inf
    watchdog.feed(1.0)
    assert not watchdog.expired(1.2)
    assert watchdog.expired(1.3)


def test_drum_geometry_sets_cable_per_pulse_and_zero_diameter_uses_depth_per_pulse():
    limits = WinchLimits()
    assert StepperSettings().cable_per_pulse(limits) == limits.depth_per_pulse
    drum = StepperSettings(drum_diameter=0.1, steps_per_revolution=200, microsteps=4,
                           gear_ratio=30.0)
    assert drum.cable_per_pulse(limits) == pytest.approx(math.pi * 0.1 / 24000)


def test_a_tare_is_refused_where_the_payload_cannot_be_at_the_surface():
    from tether_mpc.core.supervision import tare_refusal
    settings = SensorCheckSettings()  # 0.3 m cable, 5000 Pa change, 0.1 m spread
    at_surface = [pressure(0.0) + 300.0, pressure(0.01) + 300.0]  # a little weather, a wave
    assert tare_refusal(settings, at_surface, SURFACE, RHO_G, cable_out=0.2) is None
    assert tare_refusal(settings, at_surface, SURFACE, RHO_G) is None  # no winch heard
    # The case: at 1.8 m a tare was taken (anything up to 120 kPa counted as surface).
    at_depth = [pressure(1.8)] * 20
    assert 'tare_max_cable_out' in tare_refusal(settings, at_depth, SURFACE, RHO_G, 1.9)
    assert 'tare_max_change' in tare_refusal(settings, at_depth, SURFACE, RHO_G)
    assert '+1.80 m' in tare_refusal(settings, at_depth, SURFACE, RHO_G)
    lowering = [pressure(0.5 * i / 20) for i in range(20)]  # 0.5 m/s for one second
    assert 'tare_max_spread' in tare_refusal(settings, lowering, SURFACE, RHO_G, 0.1)
    # The start tare has no surface yet to compare with (e.g. a lake at altitude)...
    high_lake = [90000.0] * 20
    assert 'tare_max_change' in tare_refusal(settings, high_lake, SURFACE, RHO_G)
    assert tare_refusal(settings, high_lake, SURFACE, RHO_G, check_change=False) is None
    # ...but the cable and steadiness rules still hold, and a NaN cable out is refused.
    assert tare_refusal(settings, high_lake, SURFACE, RHO_G, 5.0, check_change=False)
    assert tare_refusal(settings, at_surface, SURFACE, RHO_G, math.nan) is not None


def test_an_absurd_pressure_is_refused_in_a_short_line():
    refusal = PressureCheck(SensorCheckSettings(), RHO_G).check(0.0, 1e300)
    assert refusal[0] == 'out of range' and len(refusal[1]) < 120  # was 300 digits long


def test_run_time_settings_go_through_retune():
    watchdog = Watchdog(0.25)
    watchdog.feed(1.0)
    watchdog.retune(1.0)
    assert not watchdog.expired(1.9) and watchdog.expired(2.1)
    check = PressureCheck(SensorCheckSettings(), RHO_G)
    assert check.check(0.0, pressure(1.0)) is None
    check.retune(SensorCheckSettings(max_vertical_speed=0.1, jump_margin=0.0), RHO_G)
    assert check.check(1.0, pressure(2.0))[0] == 'jump'  # 1 m in 1 s is now too fast
    assert check.pascal_per_metre == RHO_G
