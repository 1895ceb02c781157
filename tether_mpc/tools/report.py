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

A run folder of ``scripts/run_cast.sh`` (its ``bag/`` and ``params.yaml``) or a bare bag
folder. For each it prints the summary (the offline simulator's field names) and writes
``DIR/report.png``: depth and setpoint, tracking error, pulse rate with its limit, holds
shaded; several runs are overlaid to compare controllers. Reads bags without ROS.
"""

import argparse
import json
from pathlib import Path
import sys

from ..core.settings import shorten
from ..io.bag import read_bag
from ..io.params import collect_parameters
from ..io.params import config_dir
from ..io.runs import PlanTracker
from ..io.runs import score
from ..io.runs import SIGNALS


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


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.report',
                                     description='Summary metrics and figures of recorded runs.')
    parser.add_argument('runs', nargs='+', help='run folder or bag folder')
    parser.add_argument('--label', action='append', default=[],
                        help='label of each run in the figure (default: its controller)')
    parser.add_argument('--out', help='folder for report.png (default: the first run folder)')
    parser.add_argument('--title', help='figure title')
    parser.add_argument('--json', action='store_true', help='print the summaries as JSON')
    args = parser.parse_args(argv)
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
            print(f'== {path} ({label})')
            for key, value in summary.items():
                print(f'  {key:<22} {value:.6g}' if isinstance(value, float)
                      else f'  {key:<22} {value}')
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
