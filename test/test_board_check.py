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

"""The stepper board's STATE reports: parsed, and checked against the rates commanded."""

import pytest
from tether_mpc.core.board_check import MISMATCH_TIME
from tether_mpc.core.board_check import parse_state
from tether_mpc.core.board_check import RateCrossCheck
from tether_mpc.core.board_check import REPORT_WINDOW
from tether_mpc.core.protocol import Message
from tether_mpc.core.protocol import ProtocolError


def _state(*fields):
    return Message(1, 'STATE', tuple(str(f) for f in fields))


def test_a_state_report_is_parsed_or_refused():
    assert parse_state(_state('-512.5', '-1200', 'WDOG')) == (-512.5, -1200, 'WDOG')
    for fields, reason in [(('1', '2'), 'needs 3'), (('nan', '0', 'OK'), 'not a finite'),
                           (('1', '2.5', 'OK'), 'do not parse'), (('1', '2', 'ok'), 'flag')]:
        with pytest.raises(ProtocolError, match=reason):
            parse_state(_state(*fields))


def _follow(check, board, commands, period=0.05):
    """Command each rate for one period; the board reports board(time, rate); return faults."""
    faults = []
    for step, rate in enumerate(commands):
        now = step * period
        check.commanded(now, rate)
        fault = check.reported(now + 0.01, board(now, rate))
        if fault is not None:
            faults.append((now, fault))
    return faults


def test_a_board_that_follows_its_commands_late_and_ramping_is_never_a_fault():
    ramp = [min(6000.0 * 0.05 * k, 1500.0) for k in range(40)] + [0.0] * 20  # then a stop
    history = []

    def late(now, rate):  # two periods late, ramping down at 6000 Hz/s after the stop
        history.append(rate)
        old = history[max(len(history) - 3, 0)]
        return max(old, history[-2] - 6000.0 * 0.05) if len(history) > 1 else 0.0
    assert _follow(RateCrossCheck(mismatch_time=0.1), late, ramp) == []
    history.clear()  # the window is what allows for it: without one, the same board is a fault
    assert _follow(RateCrossCheck(window=0.01, mismatch_time=0.1), late, ramp)


def test_a_board_that_applies_another_rate_is_a_fault_once_it_lasts():
    def clamped(now, rate):  # a board whose own limit is 300 Hz
        return min(rate, 300.0)
    faults = _follow(RateCrossCheck(), clamped, [600.0] * 30)
    assert faults, 'a board at half the commanded rate must be a fault'
    first, text = faults[0]
    assert MISMATCH_TIME <= first + 0.01 < MISMATCH_TIME + 0.1
    assert 'reports 300 Hz but was commanded 600 .. 600 Hz' in text
    # One odd report among good ones is not a fault; nor are rates within the tolerance.
    check = RateCrossCheck()
    assert _follow(check, lambda now, rate: 0.0 if now == 0.5 else rate * 1.01,
                   [600.0] * 30) == []
    check.reset()
    assert check.commanded_range(0.0) is None and check.reported(0.0, 900.0) is None
    check.commanded(0.0, 100.0)
    check.commanded(0.1, 200.0)
    assert check.commanded_range(0.1 + REPORT_WINDOW) == (200.0, 200.0)
