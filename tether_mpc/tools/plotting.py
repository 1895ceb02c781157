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


"""Figures in the style of the paper's: depth and setpoint above, pulse rate below."""

import matplotlib

matplotlib.use('Agg')  # files only: no display on a buoy or in CI

import matplotlib.pyplot as plt  # noqa: E402, I100
import numpy as np  # noqa: E402


def _shade_holds(axis, time, hold_mask):
    mask = np.asarray(hold_mask, bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):
        axis.axvspan(time[start], time[min(stop, len(time) - 1)], color='0.92', zorder=0)


def plot_runs(runs, path, title='', error_panel=False, reference=None, measured=True,
              depth_label='depth (m, down)', error_limit=None):
    """
    Write a PNG of one or more runs of the same cast.

    Parameters
    ----------
    runs : list of (str, run)
        Label and run; a run has ``time``, ``setpoint``, ``measured_depth``, ``true_depth``,
        ``pulse_rate``, ``hold_mask`` and ``max_pulse_rate``.
    path : str
        Output file.
    title : str, optional
        Figure title.
    error_panel : bool, optional
        Add a panel of the tracking error (depth minus setpoint), as the paper's figures do.
    reference : tuple of (str, array_like), optional
        A label and a depth (m, per sample of the first run) drawn thin beside the setpoint.
    measured : bool, optional
        Draw each run's measured depth (pale) under its true depth.
    depth_label : str, optional
        Label of the depth axis.
    error_limit : float, optional
        Half-range of the error panel, mm (default: fitted to the data).

    """
    count = 3 if error_panel else 2
    ratios = [3, 2, 2] if error_panel else [3, 2]
    figure, axes = plt.subplots(count, 1, sharex=True, figsize=(9, 3.3 * count),
                                gridspec_kw={'height_ratios': ratios})
    depth_axis, rate_axis = axes[0], axes[-1]
    first = runs[0][1]
    for axis in axes:
        _shade_holds(axis, first.time, first.hold_mask)
    depth_axis.plot(first.time, first.setpoint, 'k--', lw=1.2, label='setpoint')
    if reference is not None:
        depth_axis.plot(first.time, reference[1], color='0.6', lw=0.8, label=reference[0])
    for label, run in runs:
        if measured:
            line, = depth_axis.plot(run.time, run.measured_depth, lw=0.6, alpha=0.45)
            line, = depth_axis.plot(run.time, run.true_depth, lw=1.4, color=line.get_color(),
                                    label=f'{label}: depth (measured pale)')
        else:
            line, = depth_axis.plot(run.time, run.true_depth, lw=1.3,
                                    label=f'{label}: true depth')
        color = line.get_color()
        if error_panel:
            axes[1].plot(run.time, 1e3 * (run.true_depth - run.setpoint), lw=1.0, color=color,
                         label=label)
        rate_axis.plot(run.time, run.pulse_rate, lw=1.0, color=color, label=label)
    limit = first.max_pulse_rate
    for sign in (1, -1):
        rate_axis.axhline(sign * limit, color='r', lw=0.8, ls=':')
    depth_axis.invert_yaxis()  # depth positive down, drawn down as in the paper
    depth_axis.set_ylabel(depth_label)
    depth_axis.legend(loc='best', fontsize=8)
    depth_axis.set_title(title or 'cast')
    if error_panel:
        axes[1].set_ylabel('error (mm, + too deep)')
        axes[1].axhline(0.0, color='k', lw=0.6)
        if error_limit is not None:
            axes[1].set_ylim(-error_limit, error_limit)
        axes[1].legend(loc='best', fontsize=8)
    rate_axis.set_ylabel('pulse rate (Hz, + pays out)')
    rate_axis.set_xlabel('time (s)   shaded: holds')
    rate_axis.set_ylim(-1.15 * limit, 1.15 * limit)
    rate_axis.legend(loc='best', fontsize=8)
    for axis in axes:
        axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
