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
Report recorded runs: the summary metrics and figures in the style of the paper's.

Usage::

    python -m tether_mpc.tools.report RUN_DIR_OR_BAG [RUN_DIR_OR_BAG ...] [--label NAME]...
        [--out DIR] [--json]
    python -m tether_mpc.tools.report --day DATA_DIR/YYYY-MM-DD [--out DIR] [--json]

A run folder of ``scripts/run_cast.sh`` (its ``bag/`` and ``params.yaml``) or a bare bag
folder. For each it prints the summary (the offline simulator's field names) and writes
``DIR/report.png``: depth and setpoint, tracking error, pulse rate with its limit, holds
shaded; several runs are overlaid to compare controllers. Reads bags without ROS.

With ``--day`` (a day folder of the mission's data files, or its ``holds.csv`` or
``holds.nc``) it prints the day's holds and writes ``DIR/holds.png`` (default: the day
folder): each hold's mean depth over its time, its standard deviation and range, the target
depth, and when it settled.
"""

import argparse
import json
from pathlib import Path
import sys

from ..core.holds import INTERRUPTED
from ..core.settings import shorten
from ..io.bag import read_bag
from ..io.daily import read_holds
from ..io.daily import utc_text
from ..io.params import collect_parameters
from ..io.params import config_dir
from ..io.runs import PlanTracker
from ..io.runs import score
from ..io.runs import SIGNALS

# Time tick labels, shortest first: the first that tells every tick apart is used (ticks
# every 10 s all read 07:24 as HH:MM; ticks a day apart need the date).
TICK_FORMATS = ('%H:%M', '%H:%M:%S', '%H:%M:%S.%f', '%m-%d %H:%M', '%m-%d %H:%M:%S.%f')


def print_summary(title, summary):
    """Print ``title``, then each figure of ``summary`` on a line of its own."""
    print(title)
    for key, value in summary.items():
        print(f'  {key:<22} {value:.6g}' if isinstance(value, float) else f'  {key:<22} {value}')


def find_bag(path):
    """Return the bag folder of a run folder or bag folder, or raise ValueError."""
    path = Path(path)
    for candidate in (path, path / 'bag'):
        if (candidate / 'metadata.yaml').is_file():
            return candidate
    raise ValueError(f'{path}: no rosbag2 bag here (no metadata.yaml in it or in bag/)')


def read_recorded(bag):
    """Return :func:`read_bag` of ``bag``; an unreadable one raises ValueError, saying why."""
    try:
        return read_bag(bag)  # its metadata through the package's bounded loader first
    except Exception as error:  # a damaged bag fails in the reader in many ways (YAML, MCAP, SQL)
        raise ValueError(f'{bag}: not a readable bag ({type(error).__name__}: '
                         f'{shorten(error, 120)})') from None


def load_run(path):
    """
    Rebuild and score the first cast recorded at ``path``.

    Returns
    -------
    tuple
        ``(run, summary)`` as :func:`tether_mpc.io.runs.score` gives.

    """
    bag = find_bag(path)
    params = [Path(path) / 'params.yaml', bag.parent / 'params.yaml']
    params = [p for p in params if p.is_file()][:1] or [config_dir() / 'tether_mpc.yaml']
    parameters = collect_parameters(params)
    messages = read_recorded(bag)
    states = [topic for topic in messages if topic.endswith('cast_state')]
    if not states:
        raise ValueError(f'{bag}: no cast_state recorded, so no cast to report')
    namespace = states[0][:-len('cast_state')]
    tracker = PlanTracker()
    for time, message in messages[states[0]]:
        tracker.update(json.loads(message.data), time)
    records = {name: [(t, m.data) for t, m in messages.get(namespace + topic, [])]
               for name, topic in SIGNALS.items()}
    status = messages.get(namespace + 'controller_status')
    status = json.loads(status[-1][1].data) if status else {}
    run, summary = score(records, tracker, parameters, status)
    summary.update(namespace=namespace.rstrip('/') or '/', bag=str(bag))
    return run, summary


def day_summary(holds):
    """Return the figures of a day's holds: counts, depths and hold times."""
    durations = [hold['end'] - hold['start'] for hold in holds]
    settled = [hold for hold in holds if hold['settled'] is not None]
    return {'holds': len(holds), 'settle_holds': sum(hold['settle'] for hold in holds),
            'settled': len(settled),
            'interrupted': sum(hold['ended'] == INTERRUPTED for hold in holds),
            'first_start': utc_text(min(hold['start'] for hold in holds)),
            'last_end': utc_text(max(hold['end'] for hold in holds)),
            'hold_time_s': sum(durations),
            'mean_settle_s': (sum(hold['settled'] - hold['start'] for hold in settled)
                              / len(settled)) if settled else None,
            'max_std_depth_m': max((hold['std_depth'] for hold in holds
                                    if hold['std_depth'] is not None), default=None)}


def time_tick_labels(moments):
    """
    Return the labels of time ticks, all different: the first of :data:`TICK_FORMATS` that can.

    Parameters
    ----------
    moments : list of datetime.datetime
        The ticks, in the time zone of the labels (UTC).

    Returns
    -------
    list of str
        One label per tick; fractions of a second to the last digit any tick needs.

    """
    labels = []
    for form in TICK_FORMATS:
        labels = [moment.strftime(form) for moment in moments]
        if '%f' in form and labels:
            # 07:23:49.9, 07:23:50.0 rather than 07:23:49.900000, 07:23:50.000000.
            zeros = min(len(label) - len(label.rstrip('0')) for label in labels)
            labels = [label[:len(label) - zeros].rstrip('.') for label in labels]
        if len(set(labels)) == len(labels):
            break
    return labels


def plot_day(holds, path, title=''):
    """Write a PNG of a day's holds: depth (m, down) against UTC time (:func:`day_figure`)."""
    import matplotlib.pyplot as plt
    figure = day_figure(holds, title)
    try:
        figure.savefig(path, dpi=110)
    finally:
        plt.close(figure)


def day_figure(holds, title=''):
    """
    Return the figure of a day's holds: depth (m, down) against UTC time.

    Each hold is a bar from its start to its end at its mean depth, with its standard
    deviation (error bar) and its range (thin line) at its middle, the target depth (x) and
    the moment it settled (triangle); interrupted holds are drawn hollow. The time ticks are
    labelled by :func:`time_tick_labels`: HH:MM, with seconds when the holds span a minute
    or two, never two alike.
    """
    from datetime import datetime
    from datetime import timezone
    import matplotlib
    matplotlib.use('Agg')  # files only: no display on a buoy or in CI
    import matplotlib.dates as mdates
    import matplotlib.pyplot as plt
    from matplotlib.ticker import Formatter

    class TickTimes(Formatter):
        """UTC labels of the time ticks, told apart; the cursor's time to the millisecond."""

        def __call__(self, value, pos=None):
            return mdates.num2date(value, timezone.utc).strftime('%H:%M:%S.%f')[:-3]

        def format_ticks(self, values):
            return time_tick_labels([mdates.num2date(value, timezone.utc) for value in values])

    def utc(seconds):
        return datetime.fromtimestamp(seconds, timezone.utc)

    figure, axis = plt.subplots(figsize=(9, 4.5))
    labelled = set()

    def label(name):
        if name in labelled:
            return None
        labelled.add(name)
        return name

    for hold in holds:
        start, end = utc(hold['start']), utc(hold['end'])
        middle = utc(0.5 * (hold['start'] + hold['end']))
        interrupted = hold['ended'] == INTERRUPTED
        axis.plot([start, middle, end], [hold['target_depth']] * 3, color='0.6', lw=0.8, ls=':',
                  label=label('target depth'))
        if hold['mean_depth'] is None:
            continue  # no depth heard in it: the target alone
        mean = hold['mean_depth']
        axis.plot([start, end], [mean, mean], color='C0', lw=3.0,
                  alpha=0.35 if interrupted else 0.8,
                  label=label('interrupted hold (pale)' if interrupted else 'hold: mean depth'))
        axis.plot([middle, middle], [hold['min_depth'], hold['max_depth']], color='C0', lw=0.8)
        axis.errorbar([middle], [mean], yerr=[[hold['std_depth']], [hold['std_depth']]],
                      fmt='o', color='C0', ms=4, capsize=3,
                      mfc='white' if interrupted else 'C0',
                      label=label('mean ± std, min .. max'))
        if hold['settled'] is not None:
            axis.plot([utc(hold['settled'])], [mean], 'v', color='C2', ms=7,
                      label=label('settled'))
    axis.invert_yaxis()  # depth positive down, drawn down
    axis.xaxis.set_major_locator(mdates.AutoDateLocator(tz=timezone.utc))
    axis.xaxis.set_major_formatter(TickTimes())
    axis.set_xlabel(f'time (UTC, {utc(holds[0]["start"]).strftime("%Y-%m-%d")})')
    axis.set_ylabel('depth (m, down)')
    axis.set_title(title or 'holds of the day')
    axis.grid(alpha=0.3)
    axis.legend(loc='best', fontsize=8)
    figure.tight_layout()
    return figure


def report_day(path, out=None, title=None, as_json=False):
    """Print a day's holds and write its figure; return the exit status."""
    try:
        holds = read_holds(path)
    except (ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    if not holds:
        print(f'error: {path}: no holds in it', file=sys.stderr)
        return 2
    summary = day_summary(holds)
    if as_json:
        print(json.dumps(summary, sort_keys=True))
    else:
        print_summary(f'== {path}', summary)
        for hold in holds:
            depth = '-' if hold['mean_depth'] is None else (
                f'{hold["mean_depth"]:.3f} ± {hold["std_depth"]:.3f} m')
            settled = '' if hold['settled'] is None else (
                f', settled after {hold["settled"] - hold["start"]:.1f} s')
            print(f'  {utc_text(hold["start"])} plan {hold["plan"]} segment {hold["segment"]}: '
                  f'{hold["end"] - hold["start"]:.1f} s at {depth} (target '
                  f'{hold["target_depth"]:g} m, {hold["samples"]} readings), ended '
                  f'{hold["ended"]}{settled}')
    folder = Path(path) if Path(path).is_dir() else Path(path).parent
    out = Path(out) if out else folder
    figure = out / 'holds.png'
    try:
        out.mkdir(parents=True, exist_ok=True)
        plot_day(holds, str(figure), title or f'holds: {folder.name}')
    except OSError as error:
        print(f'error: cannot write {figure}: {error.strerror}', file=sys.stderr)
        return 2
    print(f'figure: {figure}', file=sys.stderr if as_json else sys.stdout)
    return 0


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.report',
                                     description='Summary metrics and figures of recorded runs.')
    parser.add_argument('runs', nargs='*', help='run folder or bag folder')
    parser.add_argument('--day', help='a day folder of hold files, or its holds.csv or '
                        'holds.nc: plot the holds of that day instead')
    parser.add_argument('--label', action='append', default=[],
                        help='label of each run in the figure (default: its controller)')
    parser.add_argument('--out', help='folder for report.png (default: the first run folder)')
    parser.add_argument('--title', help='figure title')
    parser.add_argument('--json', action='store_true', help='print the summaries as JSON')
    args = parser.parse_args(argv)
    if args.day is not None:
        if args.runs:
            parser.error('--day takes no run folders')
        return report_day(args.day, args.out, args.title, args.json)
    if not args.runs:
        parser.error('give run folders, or --day')
    loaded = []
    for index, path in enumerate(args.runs):
        try:
            run, summary = load_run(path)
        except (ValueError, OSError) as error:
            print(f'error: {error}', file=sys.stderr)
            return 2
        label = args.label[index] if index < len(args.label) else summary['controller']
        loaded.append((label, run, summary))
        if args.json:
            print(json.dumps(summary, sort_keys=True))
        else:
            print_summary(f'== {path} ({label})', summary)
    from .plotting import plot_runs
    out = Path(args.out or args.runs[0])
    figure = out / 'report.png'
    try:
        out.mkdir(parents=True, exist_ok=True)
        plot_runs([(label, run) for label, run, _ in loaded], str(figure),
                  title=args.title or ', '.join(label for label, _, _ in loaded),
                  error_panel=True)
    except OSError as error:
        print(f'error: cannot write {figure}: {error.strerror}', file=sys.stderr)
        return 2
    print(f'figure: {figure}', file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == '__main__':
    sys.exit(main())
