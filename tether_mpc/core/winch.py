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
The winch driver: from a commanded pulse rate to the rate the motor is given, and why.

:class:`WinchDriver` is the one block between the controller and the motor, run by the
``stepper_pfm`` node online and by the offline simulator: the command watchdog (no command for
``command_timeout``: ramp down at ``max_pulse_accel``), the safety layer
(:class:`~tether_mpc.core.safety.SafetyGuard`: stops, latches, the depth envelope, the
cable-out count) and the motor's rate and acceleration limits
(:class:`~tether_mpc.core.stepper.PulseLimiter`). Pulse rates are Hz, positive paying out
(payload going down); depths m, positive down; times s on the caller's one clock.
"""

from .safety import SafetyGuard
from .safety import SafetySettings
from .settings import DepthEnvelope
from .settings import WinchLimits
from .stepper import PulseLimiter
from .supervision import StepperSettings
from .supervision import Watchdog
from .trajectory import DONE
from .trajectory import HOLDING
from .trajectory import MOVING

# s: the longest interval one rate change is limited over; a late update (a stalled executor)
# must not let the rate jump by the whole time it was away.
MAX_STEP = 0.1


class WinchDriver:
    """
    The stepper's limits, the safety layer and the command watchdog, stepped as one.

    Parameters
    ----------
    limits : WinchLimits
        ``max_pulse_rate`` (Hz), ``max_pulse_accel`` (Hz/s), ``depth_per_pulse`` (m).
    safety : SafetySettings
        The safety layer's limits.
    envelope : DepthEnvelope
        ``surface_margin`` and ``max_depth``, m.
    command_timeout : float
        No command for this long ramps the motor down, s.
    cable_per_pulse : float, optional
        Cable paid out per pulse, m (the drum geometry); ``depth_per_pulse`` if not given.
    initial_cable_out : float, optional
        Cable out at the start, m, counted from the surface.
    start_time : float, optional
        The driver's clock at the start, s.

    """

    def __init__(self, limits, safety, envelope, command_timeout, cable_per_pulse=None,
                 initial_cable_out=0.0, start_time=0.0):
        self.limiter = PulseLimiter(limits)
        self.guard = SafetyGuard(safety, envelope, limits.depth_per_pulse, cable_per_pulse,
                                 initial_cable_out)
        self.watchdog = Watchdog(command_timeout)
        self.time = float(start_time)
        self.commanded_rate = 0.0      # Hz: the last command, or 0 once the watchdog stopped it
        self.watchdog_stopped = False  # commands stopped coming, and the motor was ramped down
        self.hold = None               # what held the last step (the first reason), or None

    @classmethod
    def from_settings(cls, settings, start_time=0.0):
        """Make the driver from a node's settings ``{class: instance}`` (``stepper_pfm``'s)."""
        stepper, limits = settings[StepperSettings], settings[WinchLimits]
        return cls(limits, settings[SafetySettings], settings[DepthEnvelope],
                   stepper.command_timeout, stepper.cable_per_pulse(limits),
                   stepper.initial_cable_out, start_time)

    @property
    def rate(self):
        """Return the pulse rate the motor is given now, Hz (positive paying out)."""
        return self.limiter.rate

    @property
    def cable_per_pulse(self):
        """Return the cable paid out per pulse, m."""
        return self.guard.cable_per_pulse

    @property
    def cable_out(self):
        """Return the cable paid out, m, counted from the pulses applied."""
        return self.guard.cable_out

    @property
    def max_cable_out(self):
        """Return the cable-out limit, m."""
        return self.guard.max_cable_out

    @property
    def holding(self):
        """Return every reason that held the last step, the first first (tuple of str)."""
        return self.guard.holding

    @property
    def latches(self):
        """Return the latched stops in place, in the order they came (list of str)."""
        return self.guard.latches

    @property
    def stopped(self):
        """Return whether the motor is held whatever is commanded (not only one way)."""
        return self.guard.stopped

    @property
    def contested(self):
        """Return why an input is held: more than one node publishes it; None if not."""
        return self.guard.contested

    def command_age(self, now):
        """Return seconds since the last command at ``now`` (infinite if none came)."""
        return self.watchdog.age(now)

    def command_expired(self, now):
        """Return True when commands have stopped at ``now`` while the motor still turns."""
        return self.watchdog.expired(now) and self.limiter.rate != 0.0

    def step(self, commanded_rate, dt):
        """
        Advance by ``dt`` seconds and return the pulse rate the motor is given, Hz.

        Parameters
        ----------
        commanded_rate : float or None
            A new command, Hz (positive paying out), taken at the end of ``dt``; None when
            none came (a heartbeat, an operator stop): the last one is followed, or 0 once
            the command watchdog has expired.
        dt : float
            Time passed since the last step, s; the rate given over it is counted as cable
            paid out. A negative one counts as none.

        Returns
        -------
        float
            The rate now, within the motor's limits; 0 at once while the safety layer holds.

        """
        dt = max(dt, 0.0)
        now = self.time + dt
        if commanded_rate is not None:
            self.watchdog.feed(now)
            self.watchdog_stopped = False
            self.commanded_rate = commanded_rate
        elif self.command_expired(now):
            self.watchdog_stopped = True
            self.commanded_rate = 0.0
        self.guard.applied(self.limiter.rate, dt)  # the rate held since the last step
        allowed, self.hold = self.guard.limit(now, self.commanded_rate)
        if self.hold is not None:
            self.limiter.stop()  # the safety layer stops at once; it does not ramp
        else:
            self.limiter.step(allowed, min(dt, MAX_STEP))
        self.time = now
        return self.limiter.rate

    def read_depth(self, depth, now):
        """Take a depth reading (m, positive down) made at ``now`` (s)."""
        self.guard.depth(now, depth)

    def follow_plan(self, state):
        """
        Take the planner's cast state (a parsed ``cast_state``) for the overrun check.

        A move or hold gives the target and its planned arrival; waiting, or a plan paused by
        a hold, is no move to overrun; ``done`` keeps the last target.
        """
        if state['state'] in (MOVING, HOLDING):
            self.guard.plan(state['target_depth'], state['hold_start'])
        elif state['state'] != DONE:
            self.guard.plan(None, None)

    def operator_stop(self, stop):
        """Latch (True) or release (False) the operator stop; return the latches released."""
        return self.guard.operator_stop(stop)

    def latch(self, reason):
        """Stop the motor at once and hold it for ``reason`` (text) until released."""
        self.limiter.stop()
        self.guard.latch(reason)

    def contest(self, reason):
        """Hold the motor for ``reason`` (an input with more than one publisher); None: end."""
        self.guard.contest(reason)

    def restore(self, cable_out, known=True, latches=()):
        """
        Take what was kept across a restart: the cable out (m), whether it is believed, latches.

        ``known`` False holds paying out (reeling in stays allowed); each latch in ``latches``
        stops the motor until released, as when it first latched.
        """
        self.guard.set_cable_out(cable_out, known)
        for reason in latches:
            self.latch(reason)

    @property
    def cable_known(self):
        """Return whether the cable out is believed (False: paying out is held)."""
        return self.guard.cable_known

    def halt(self):
        """Set the rate to 0 at once, counting nothing (the board's link was lost or is new)."""
        self.limiter.stop()

    def stop(self, dt):
        """Count the rate held for the last ``dt`` s, then stop at once (shutdown); return 0."""
        dt = max(dt, 0.0)
        self.guard.applied(self.limiter.rate, dt)
        self.commanded_rate = 0.0
        self.time += dt
        return self.limiter.stop()

    def retune(self, changed):
        """
        Take run-time settings changes ``{class: instance}`` (the others are ignored).

        ``StepperSettings`` gives the command timeout; ``SafetySettings`` the safety limits.
        """
        if StepperSettings in changed:
            self.watchdog.retune(changed[StepperSettings].command_timeout)
        if SafetySettings in changed:
            self.guard.retune(changed[SafetySettings])


__all__ = ['MAX_STEP', 'WinchDriver']
