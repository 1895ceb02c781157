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
A run rebuilt from the stack's messages (live or from a bag), scored like an offline run.

ROS-free: :class:`PlanTracker` follows ``cast_state`` (JSON), :func:`rebuild_run` puts the
recorded streams on the depth readings' times, :func:`score` gives the offline simulator's
summary fields.
"""

import csv
import math

import numpy as np

from .params import node_settings
from ..core.cast_state import PAUSED
from ..core.cast_state import RESUMED
from ..core.dmc import DmcSettings
from ..core.metrics import summarize
from ..core.plant import PlantSettings
from ..core.settings import WinchLimits
from ..core.trajectory import DONE
from ..core.trajectory import HOLDING

# Name in a run: topic, relative to the stack's namespace.
SIGNALS = {'depth': 'depth', 'true_depth': 'sim/true_depth', 'setpoint': 'depth_setpoint',
           'pulse_rate': 'winch/pulse_rate'}


class PlanTracker:
    """
    Follows ``cast_state`` messages: the first plan seen, its holds, when it was done.

    The planner's times are on its steady clock; the records may be on another (a bag's are
    the recorder's ROS time). :attr:`offset` is the records' clock minus the planner's, taken
    from the promptest cast state (its ``time`` against when it was received), and
    :meth:`span` and :meth:`hold_intervals` give the plan on the records' clock.
    """

    def __init__(self):
        self.plan = None
        # (plan, hold start) -> hold end: the latest, since a hold "until settled" that
        # settles is republished with its new, earlier end.
        self.holds = {}
        self.done_at = None
        self.latest = {}
        self.offset = math.inf
        self.start = None  # the tracked cast's start, s (a resumed plan keeps it)

    def update(self, state, now):
        """Take one cast state (a dict) received at ``now`` (s, the records' clock)."""
        self.latest = state
        if isinstance(state.get('time'), (int, float)):
            self.offset = min(self.offset, now - state['time'])
        if state.get('plan', 0) < 1:
            return
        if self.plan is None:
            if 'plan_start' not in state:
                return  # a plan seen first while paused: wait for its times
            self.plan = state
            self.start = state['plan_start']
        elif state['plan'] != self.plan['plan']:
            if self.done_at is not None or not _resumes(state, self.plan):
                return
            self.plan = state  # the rest of the tracked cast, after a latched hold
        if state['state'] == HOLDING:
            self.holds[(state['plan'], state['hold_start'])] = state['hold_end']
        if state['state'] == DONE and self.done_at is None:
            self.done_at = now
            self.plan = state

    @property
    def paused(self):
        """Whether the tracked cast is paused by a latched safety hold."""
        return self.plan is not None and self.latest.get('state') == PAUSED and (
            self.latest.get('plan') == self.plan['plan'])

    def _shift(self):
        return self.offset if math.isfinite(self.offset) else 0.0

    def span(self):
        """Return the plan's ``(start, end)``, s, on the records' clock."""
        shift = self._shift()
        return self.start + shift, self.plan['plan_end'] + shift

    def hold_intervals(self):
        """Return the plan's holds ``[(start, end), ...]``, s, on the records' clock."""
        shift = self._shift()
        return [(start + shift, end + shift)
                for (_, start), end in sorted(self.holds.items(), key=lambda hold: hold[0][1])]


def _resumes(state, plan):
    # The planner re-times what is left of a paused cast as a new plan, its source marked.
    base = plan.get('source', '').removesuffix(RESUMED)
    return state.get('source') == base + RESUMED


class RecordedRun:
    """A run rebuilt from messages, with the attributes the plots and metrics use."""

    def __init__(self, time, setpoint, measured_depth, true_depth, pulse_rate, hold_mask,
                 max_pulse_rate):
        self.time = time
        self.setpoint = setpoint
        self.measured_depth = measured_depth
        self.true_depth = true_depth
        self.pulse_rate = pulse_rate
        self.hold_mask = hold_mask
        self.max_pulse_rate = max_pulse_rate


def rebuild_run(records, holds, plan_start, plan_end, max_pulse_rate):
    """
    Put the recorded streams on the depth readings' times within the plan.

    Parameters
    ----------
    records : dict
        ``{signal: [(receive_time, value), ...]}`` for the names in :data:`SIGNALS`.
    holds : list of (float, float)
        Hold intervals, s.
    plan_start, plan_end : float
        The plan's time span, s.
    max_pulse_rate : float
        Pulse limit, Hz.

    Returns
    -------
    RecordedRun

    """
    def stream(name):
        values = np.array(records.get(name) or [(math.nan, math.nan)], dtype=float)
        return values[:, 0], values[:, 1]

    depth_t, depth = stream('depth')
    keep = (depth_t >= plan_start) & (depth_t < plan_end)
    time, measured = depth_t[keep], depth[keep]
    if time.size < 2:
        raise ValueError('fewer than 2 depth readings during the plan')
    setpoint = np.interp(time, *stream('setpoint'))
    true_t, true_v = stream('true_depth')
    true_depth = np.interp(time, true_t, true_v) if np.isfinite(true_t).any() else None
    rate_t, rate_v = stream('pulse_rate')
    # The rate applied from each reading to the next: the last one reported before the next.
    following = np.append(time[1:], time[-1] + np.median(np.diff(time)))
    index = np.searchsorted(rate_t, following, side='left') - 1
    pulse_rate = np.where(index >= 0, rate_v[np.clip(index, 0, None)], 0.0)
    hold_mask = np.zeros(time.shape, bool)
    for start, end in holds:
        hold_mask |= (time >= start) & (time < end)
    return RecordedRun(time - plan_start, setpoint, measured,
                       measured if true_depth is None else true_depth, pulse_rate, hold_mask,
                       max_pulse_rate)


def write_samples(run, path):
    """Write a run's samples as CSV (time from the plan start, s)."""
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['time_s', 'setpoint_m', 'depth_m', 'true_depth_m', 'pulse_rate_hz',
                         'holding'])
        for row in zip(run.time, run.setpoint, run.measured_depth, run.true_depth,
                       run.pulse_rate, run.hold_mask):
            writer.writerow([f'{row[0]:.4f}', f'{row[1]:.6f}', f'{row[2]:.6f}', f'{row[3]:.6f}',
                             f'{row[4]:.3f}', int(row[5])])


def read_samples(path, max_pulse_rate):
    """Read ``samples.csv`` back as a :class:`RecordedRun`."""
    data = np.genfromtxt(path, delimiter=',', names=True)
    return RecordedRun(data['time_s'], data['setpoint_m'], data['depth_m'],
                       data['true_depth_m'], data['pulse_rate_hz'], data['holding'] > 0,
                       max_pulse_rate)


def score(records, tracker, parameters, status=None):
    """
    Return ``(run, summary)`` of the tracker's plan from recorded streams.

    Parameters
    ----------
    records : dict
        ``{signal: [(time_s, value), ...]}`` for the names in :data:`SIGNALS`.
    tracker : PlanTracker
        Fed with the run's cast states; its plan must be done.
    parameters : dict
        The run's merged parameters (limits, controller, seed).
    status : dict, optional
        The controller's last ``controller_status``.

    """
    status = status or {}
    if tracker.done_at is None:
        raise ValueError('the cast was not done in this recording')
    max_rate = node_settings(parameters, 'stepper_pfm')[WinchLimits].max_pulse_rate
    run = rebuild_run(records, tracker.hold_intervals(), *tracker.span(), max_rate)
    has_truth = bool(records.get('true_depth'))
    summary = summarize(run.time, run.setpoint, run.measured_depth, run.pulse_rate,
                        run.max_pulse_rate, run.true_depth if has_truth else None,
                        run.hold_mask)
    dmc = node_settings(parameters, 'dmc_controller')[DmcSettings]
    plant = node_settings(parameters, 'sim_plant')[PlantSettings]
    summary.update(controller=status.get('mode', dmc.mode), seed=plant.seed,
                   control_period_s=dmc.control_period, qp_solves=status.get('qp_solves'),
                   qp_fallbacks=status.get('qp_fallbacks'),
                   plan_source=tracker.plan.get('source'))
    return run, summary
