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

"""What the winch believes after a restart: cable out, tare, the plan cut short (no ROS)."""

import pytest
from tether_mpc.core.restart import cable_uncertainty
from tether_mpc.core.restart import CableOutRestart
from tether_mpc.core.restart import CHECKED
from tether_mpc.core.restart import CHECKING
from tether_mpc.core.restart import CLEAN
from tether_mpc.core.restart import CROSS_CHECK_TOLERANCE
from tether_mpc.core.restart import FIRST
from tether_mpc.core.restart import parse_stepper_state
from tether_mpc.core.restart import plan_to_resume
from tether_mpc.core.restart import planner_state
from tether_mpc.core.restart import recovery_plan
from tether_mpc.core.restart import recovery_source
from tether_mpc.core.restart import RestartSettings
from tether_mpc.core.restart import stepper_state
from tether_mpc.core.restart import stored_tare
from tether_mpc.core.restart import SURFACE_TOLERANCE
from tether_mpc.core.restart import SURFACED
from tether_mpc.core.restart import UNKNOWN
from tether_mpc.core.restart import write_due
from tether_mpc.core.safety import OPERATOR
from tether_mpc.core.safety import SafetySettings
from tether_mpc.core.settings import DepthEnvelope
from tether_mpc.core.settings import SettingsError
from tether_mpc.core.settings import WinchLimits
from tether_mpc.core.trajectory import Trajectory
from tether_mpc.core.winch import WinchDriver

NOW = 1.8e9  # s, UTC
UNCERTAINTY = cable_uncertainty(1500.0, 0.3, 0.5e-3)
LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=0.5e-3)


def rules():
    return CableOutRestart(UNCERTAINTY, surface_margin=0.0, max_cable_out=10.0)


def stored(cable_out=4.0, latches=(), known=True, clean=False, utc=NOW - 60.0):
    return stepper_state(cable_out, latches, known, clean, utc)


def test_the_uncertainty_is_what_the_motor_could_pay_out_between_writes():
    assert UNCERTAINTY == pytest.approx(1500.0 * 0.3 * 0.5e-3)  # 0.225 m
    assert cable_uncertainty(-1500.0, -1.0, 0.5e-3) == 0.0


def test_a_first_start_takes_initial_cable_out():
    restart = rules()
    decision = restart.start(None, None, 2.5, NOW)
    assert (decision.cable_out, decision.known, decision.latches) == (2.5, True, ())
    assert restart.status == FIRST and decision.level == 'info'
    assert restart.depth(9.0) is None  # nothing to check on a first start


def test_a_clean_stop_gives_its_count_exactly_and_its_latches():
    restart = rules()
    decision = restart.start(stored(4.1234, [OPERATOR], clean=True), None, 0.0, NOW)
    assert (decision.cable_out, decision.known, decision.latches) == (4.1234, True, (OPERATOR,))
    assert restart.status == CLEAN and decision.level == 'info'
    assert '60 s old' in decision.message and OPERATOR in decision.message
    assert restart.depth(9.0) is None


def test_an_unclean_count_is_held_for_its_cross_check_then_believed_or_raised_to_the_depth():
    restart = rules()
    decision = restart.start(stored(4.0, [OPERATOR]), None, 0.0, NOW)
    assert restart.status == CHECKING and not decision.known and decision.level == 'warning'
    assert decision.latches == (OPERATOR,)  # a latch kept by an unclean stop still holds
    checked = restart.depth(3.2)
    assert restart.status == CHECKED and checked.known and checked.cable_out == 4.0
    assert restart.depth(9.0) is None  # checked once, at the first reading
    deeper = rules()
    deeper.start(stored(4.0), None, 0.0, NOW)
    # Deeper than the count, but within what the motor could have paid out unwritten.
    assert deeper.depth(4.2).cable_out == 4.2 and deeper.known


def test_a_depth_past_the_count_and_its_uncertainty_makes_it_unknown():
    restart = rules()
    restart.start(stored(4.0), None, 0.0, NOW)
    limit = 4.0 + UNCERTAINTY + CROSS_CHECK_TOLERANCE
    decision = restart.depth(limit + 0.01)
    assert restart.status == UNKNOWN and not decision.known and decision.level == 'error'
    assert 'the count is wrong' in decision.message and f'{limit + 0.01:.3f}' in decision.message
    # Counted from the most that can be out, so that no rule on the count errs unsafe.
    assert decision.cable_out == 10.0
    edge = rules()
    edge.start(stored(4.0), None, 0.0, NOW)
    assert edge.depth(limit).known


@pytest.mark.parametrize('state, problem, why', [
    (None, 'state file x refused: not JSON (cut short or damaged) (moved to x.bad)', 'not JSON'),
    ({'cable_out': 'deep', 'latches': [], 'cable_out_known': True, 'clean': True, 'utc': NOW},
     None, 'cable_out'),
    ({'cable_out': 1.0, 'latches': 'operator stop', 'cable_out_known': True, 'clean': True,
      'utc': NOW}, None, 'latches'),
    ({'cable_out': 1.0, 'latches': [], 'clean': True, 'utc': NOW}, None, 'cable_out_known'),
    (stored(known=False, clean=True), None, 'already unknown'),
])
def test_a_damaged_or_unbelievable_state_leaves_the_cable_out_unknown(state, problem, why):
    restart = rules()
    decision = restart.start(state, problem, 0.0, NOW)
    assert not decision.known and restart.status == UNKNOWN and decision.level == 'error'
    assert why in decision.message and 'paying out is held' in decision.message
    assert decision.cable_out == 10.0


def test_an_unknown_count_starts_again_from_the_depth_at_the_surface_only():
    restart = rules()
    restart.start(None, 'cut short', 0.0, NOW)
    assert restart.depth(3.0) is None and restart.depth(SURFACE_TOLERANCE + 0.01) is None
    decision = restart.depth(0.04)
    assert decision.known and decision.cable_out == 0.04 and restart.status == SURFACED
    assert restart.depth(0.0) is None
    margin = CableOutRestart(UNCERTAINTY, surface_margin=0.5, max_cable_out=10.0)
    margin.start(None, 'cut short', 0.0, NOW)
    assert margin.depth(0.55).known  # within surface_margin + the tolerance


def test_the_stored_state_round_trips_and_a_repeated_latch_is_kept_once():
    state = stored(3.5, [OPERATOR, OPERATOR, 'stall or slack'], clean=True)
    assert parse_stepper_state(state) == (3.5, [OPERATOR, 'stall or slack'], True, True,
                                          NOW - 60.0)


def test_writes_are_at_once_for_latches_and_flags_and_bounded_for_the_count():
    written = stored(4.0)
    assert write_due(None, stored(4.0), 0.0)
    assert not write_due(written, stored(4.0, utc=NOW), 10.0)  # only the time changed
    assert not write_due(written, stored(4.01), 0.1)
    assert write_due(written, stored(4.01), 0.25)
    assert write_due(written, stored(4.0, [OPERATOR]), 0.0)
    assert write_due(written, stored(4.0, clean=True), 0.0)
    assert write_due(written, stored(4.0, known=False), 0.0)


def test_the_count_and_its_limit_work_from_a_restored_state_in_the_driver():
    """The second line of the envelope (max_cable_out on the count) from a restored count."""
    restart = CableOutRestart(UNCERTAINTY, 0.0, 5.0)
    decision = restart.start(stored(4.9, clean=True), None, 0.0, NOW)
    winch = WinchDriver(LIMITS, SafetySettings(max_cable_out=5.0),
                        DepthEnvelope(max_depth=10.0), 0.25)
    winch.restore(decision.cable_out, decision.known, decision.latches)
    t = 0.0
    while t < 2.0:
        winch.read_depth(2.0, t)  # a wrong depth: the count alone stops the payout
        winch.step(1500.0, 0.05)
        t += 0.05
    assert winch.rate == 0.0 and 5.0 <= winch.cable_out <= 5.0 + 1500.0 * 0.5e-3 * 0.05


def test_a_stored_tare_is_taken_inside_its_range_only():
    assert stored_tare({'surface_pressure': 101000.0, 'utc': NOW}, 5e4, 1.2e5) == (101000.0,
                                                                                   NOW)
    for state in ({'surface_pressure': 3e5, 'utc': NOW}, {'surface_pressure': None, 'utc': NOW},
                  {'surface_pressure': 101000.0}, {'surface_pressure': True, 'utc': NOW}):
        with pytest.raises(ValueError):
            stored_tare(state, 5e4, 1.2e5)


def cast(state, plan=3, source='cast_plan'):
    return {'state': state, 'plan': plan, 'source': source}


@pytest.mark.parametrize('state, running', [('moving', True), ('holding', True),
                                            ('paused', True), ('done', False),
                                            ('waiting', False)])
def test_a_plan_cut_short_is_one_that_was_moving_holding_or_paused(state, running):
    kept = planner_state(cast(state), False, NOW)
    assert kept['running'] is running
    assert plan_to_resume(kept) == (('cast_plan', 3) if running else None)


def test_a_clean_stop_and_a_pending_recovery_are_kept_as_such():
    assert plan_to_resume(planner_state(cast('moving'), True, NOW)) is None
    pending = planner_state(cast('waiting', 0, ''), False, NOW, pending=('cast_plan', 7))
    assert plan_to_resume(pending) == ('cast_plan', 7)  # a second crash still knows of it


@pytest.mark.parametrize('change', [{'running': 1}, {'plan': -1}, {'plan': 'x'},
                                    {'source': None}, {'state': 'flying'}, {'clean': None}])
def test_a_malformed_planner_state_is_refused(change):
    with pytest.raises(ValueError):
        plan_to_resume(dict(planner_state(cast('moving'), False, NOW), **change))


def test_the_recovery_source_names_the_action_and_the_plan_cut_short():
    text = recovery_source('surface', 'cast_plan', 4)
    assert text == 'restart recovery (surface): the stack stopped during cast_plan (plan 4)'
    assert len(recovery_source('hold', 'x' * 1000, 4)) < 200


def trajectory(plan):
    return Trajectory(plan, LIMITS, envelope=DepthEnvelope(max_depth=10.0))


def test_the_surface_recovery_comes_up_no_faster_than_restart_speed():
    plan = recovery_plan(RestartSettings(restart_speed=0.1), 6.0, 0.6, 2.4)
    path = trajectory(plan)
    assert path.final_depth == 0.0 and path.setpoint(0.0) == 6.0
    speeds = [abs(path.depth_rate(t / 10.0)) for t in range(int(path.duration * 10) + 1)]
    assert max(speeds) == pytest.approx(0.1, rel=1e-3)
    # A restart_speed above the planning limit gives way to it.
    fast = trajectory(recovery_plan(RestartSettings(restart_speed=1.0), 6.0, 0.6, 2.4))
    assert fast.duration == pytest.approx(1.5 * 6.0 / 0.6)


def test_the_hold_recovery_stays_where_the_payload_is():
    path = trajectory(recovery_plan(RestartSettings(restart_action='hold'), 4.5, 0.6, 2.4))
    assert path.final_depth == 4.5 and path.duration == 0.0
    assert trajectory(recovery_plan(RestartSettings(), -0.2, 0.6, 2.4)).final_depth == 0.0


@pytest.mark.parametrize('values', [{'restart_action': 'dive'}, {'restart_speed': 0.0},
                                    {'restart_speed': 2.0}])
def test_restart_settings_are_checked(values):
    with pytest.raises(SettingsError):
        RestartSettings(**values)


def test_the_slowest_restart_speed_still_fits_a_plan_from_the_deepest_depth():
    deepest = DepthEnvelope.specs()['max_depth'][1].high
    slowest = RestartSettings.specs()['restart_speed'][1].low
    plan = recovery_plan(RestartSettings(restart_speed=slowest), deepest, 0.6, 2.4)
    Trajectory(plan, LIMITS, envelope=DepthEnvelope(max_depth=deepest))  # no CastPlanError
