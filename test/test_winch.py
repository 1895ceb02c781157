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

"""The winch driver: motor limits, command watchdog and safety layer as one block (no ROS)."""

import math

import pytest
from tether_mpc.core.cast_state import cast_state
from tether_mpc.core.node_settings import NODE_SETTINGS
from tether_mpc.core.safety import BOARD
from tether_mpc.core.safety import BOTTOM
from tether_mpc.core.safety import CABLE
from tether_mpc.core.safety import CABLE_UNKNOWN
from tether_mpc.core.safety import NO_DEPTH
from tether_mpc.core.safety import OPERATOR
from tether_mpc.core.safety import OVERRUN
from tether_mpc.core.safety import SafetySettings
from tether_mpc.core.settings import DepthEnvelope
from tether_mpc.core.settings import WinchLimits
from tether_mpc.core.supervision import StepperSettings
from tether_mpc.core.trajectory import move_plan
from tether_mpc.core.trajectory import Trajectory
from tether_mpc.core.winch import MAX_STEP
from tether_mpc.core.winch import WinchDriver

PERIOD = 0.05
LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=0.5e-3)
ENVELOPE = DepthEnvelope(max_depth=10.0, surface_margin=0.0)


def driver(timeout=0.25, **safety):
    return WinchDriver(LIMITS, SafetySettings(**safety), ENVELOPE, timeout)


def follow(winch, seconds, rate, depth=5.0):
    """Command ``rate`` every period with a fresh depth; return the rates applied."""
    rates = []
    for _ in range(int(round(seconds / PERIOD))):
        winch.read_depth(depth, winch.time + PERIOD)
        rates.append(winch.step(rate, PERIOD))
    return rates


def test_a_command_ramps_at_the_acceleration_limit_and_clips_at_the_rate_limit():
    winch = driver()
    rates = follow(winch, 0.5, 1e9)
    assert rates[:3] == pytest.approx([300.0, 600.0, 900.0])
    assert rates[-1] == 1500.0
    assert winch.hold is None and winch.holding == ()
    assert follow(winch, 0.1, math.nan) == pytest.approx([1200.0, 900.0])  # not finite: stop
    # A late step (a stalled executor) changes the rate by at most MAX_STEP's worth.
    winch.read_depth(5.0, winch.time + 1.0)
    assert winch.step(-1500.0, 1.0) == pytest.approx(900.0 - 6000.0 * MAX_STEP)


def test_no_command_for_the_timeout_ramps_the_motor_down_until_commands_return():
    winch = driver(timeout=0.225)
    follow(winch, 0.5, 1500.0)
    assert not winch.command_expired(winch.time + 0.2)
    assert winch.command_expired(winch.time + 0.3)
    rates = []
    for _ in range(8):  # heartbeats, no command
        winch.read_depth(5.0, winch.time + PERIOD)
        rates.append(winch.step(None, PERIOD))
    assert rates[:4] == pytest.approx([1500.0] * 4)  # inside the timeout: the last command
    assert winch.watchdog_stopped and rates[4:] == pytest.approx([1200.0, 900.0, 600.0, 300.0])
    assert winch.command_age(winch.time) == pytest.approx(0.4)
    follow(winch, PERIOD, 100.0)
    assert not winch.watchdog_stopped and winch.commanded_rate == 100.0


def test_the_safety_layer_stops_at_once_and_holds_one_way_at_the_envelope():
    winch = driver()
    assert winch.step(500.0, PERIOD) == 0.0 and winch.hold == NO_DEPTH and winch.stopped
    follow(winch, 0.5, 1500.0)
    assert winch.rate == 1500.0
    assert follow(winch, PERIOD, 1500.0, depth=10.0) == [0.0]  # at once, not ramped
    assert winch.hold == BOTTOM and not winch.stopped  # one way only
    assert follow(winch, PERIOD, -600.0, depth=10.0) == [-300.0]  # reeling in is allowed


def test_the_cable_out_is_counted_from_the_rates_applied_and_holds_paying_out():
    # No stall check: the depth here is wrong on purpose.
    safety = SafetySettings(max_cable_out=1.0, stall_fraction=0.0)
    winch = WinchDriver(LIMITS, safety, ENVELOPE, 0.25, cable_per_pulse=1e-3,
                        initial_cable_out=0.5)
    rates = follow(winch, 2.0, 1000.0, depth=0.2)  # a wrong, shallow depth cannot move the line
    # Each step counts the rate held over the period before it.
    assert winch.cable_out == pytest.approx(0.5 + 1e-3 * PERIOD * sum(rates[:-1]))
    assert winch.cable_out >= 1.0 and rates[-1] == 0.0 and winch.holding == (CABLE,)
    assert winch.cable_out <= 1.0 + 1000.0 * PERIOD * 1e-3 + 1e-9  # within one update
    assert follow(winch, PERIOD, -600.0, depth=0.2) == [-300.0]  # reeling in is allowed


def test_latches_stop_until_the_operator_releases_them_and_say_which():
    winch = driver(overrun_time=1.0, overrun_tolerance=0.2)
    follow(winch, 0.5, 1000.0, depth=2.0)
    trajectory = Trajectory(move_plan(2.0, 3.0, move_time=0.1), LIMITS)
    winch.follow_plan(cast_state(0.05, trajectory))  # arrival at 0.1 s; the payload stays
    follow(winch, 0.8, 1000.0, depth=2.0)
    assert winch.latches == [OVERRUN] and winch.rate == 0.0 and winch.stopped
    winch.operator_stop(True)
    winch.latch(BOARD)
    assert winch.rate == 0.0 and winch.latches == [OVERRUN, OPERATOR, BOARD]
    assert winch.operator_stop(False) == [OVERRUN, OPERATOR, BOARD]
    assert follow(winch, PERIOD, 1000.0, depth=2.0) == [300.0]  # and the old plan is forgotten
    winch.follow_plan(cast_state(winch.time, None))  # waiting: no move to overrun
    assert follow(winch, 0.5, 1000.0, depth=2.0)[-1] == 1000.0 and winch.latches == []


def test_a_contested_input_holds_both_ways_and_shutdown_counts_then_stops():
    winch = driver()
    follow(winch, 0.5, 1000.0)
    winch.contest('more than one publisher of /depth (a, b)')
    assert follow(winch, PERIOD, -1000.0) == [0.0] and winch.stopped
    winch.contest(None)
    follow(winch, 0.5, 1000.0)
    cable = winch.cable_out
    assert winch.stop(0.1) == 0.0 and winch.rate == 0.0 and winch.commanded_rate == 0.0
    assert winch.cable_out == pytest.approx(cable + 1000.0 * 0.1 * LIMITS.depth_per_pulse)
    winch.halt()  # the board link: zero at once, nothing counted
    assert winch.rate == 0.0 and winch.cable_out == pytest.approx(cable + 0.05)


def test_run_time_changes_go_through_retune_and_settings_build_the_driver():
    settings = {cls: cls() for cls in NODE_SETTINGS['stepper_pfm']}
    settings[StepperSettings] = StepperSettings(drum_diameter=0.1, steps_per_revolution=200,
                                                microsteps=8, gear_ratio=15.0)
    winch = WinchDriver.from_settings(settings, start_time=100.0)
    assert winch.time == 100.0
    assert winch.cable_per_pulse == pytest.approx(math.pi * 0.1 / 24000)
    winch.retune({StepperSettings: StepperSettings(command_timeout=2.0),
                  SafetySettings: SafetySettings(depth_timeout=5.0)})
    assert winch.watchdog.timeout == 2.0 and winch.guard.settings.depth_timeout == 5.0
    winch.read_depth(1.0, 100.0)
    assert winch.step(100.0, 4.0) == pytest.approx(100.0)  # depth 4 s old is fresh enough now


def test_a_restored_state_gives_the_count_its_latches_and_holds_paying_out_while_unknown():
    winch = driver()
    winch.restore(7.25, known=True, latches=(OPERATOR, BOARD))
    assert winch.cable_out == 7.25 and winch.cable_known
    assert follow(winch, 0.2, -500.0)[-1] == 0.0 and winch.holding[:2] == (OPERATOR, BOARD)
    assert winch.operator_stop(False) == [OPERATOR, BOARD]
    winch.restore(3.0, known=False)
    assert not winch.cable_known
    assert set(follow(winch, 0.5, 800.0, depth=3.0)) == {0.0}
    assert winch.holding == (CABLE_UNKNOWN,) and winch.cable_out == 3.0
    up = follow(winch, 0.5, -800.0, depth=3.0)
    assert up[-1] == -800.0 and winch.cable_out < 3.0  # reeling in counts down
    winch.restore(0.05)
    assert follow(winch, 0.5, 800.0, depth=0.05)[-1] == 800.0


def test_a_driver_never_restored_keeps_its_count_known():
    winch = driver()
    assert winch.cable_known and follow(winch, 0.5, 800.0)[-1] == 800.0
