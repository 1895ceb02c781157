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
One run prepared: parameters merged and checked as the nodes will check them, the cast fixed.

Usage (``scripts/run_cast.sh`` and the other stack scripts call it before starting any node)::

    python -m tether_mpc.tools.prepare --out DIR [--cast CAST.yaml] [--params P.yaml]...
        [--set NODE.PARAM=VALUE]... [--start-delay S]

Writes ``DIR/params.yaml`` (the shipped defaults, then each ``--params`` file, then each
``--set``, every node keyed ``/**/NODE`` so it matches in any namespace) and ``DIR/cast.yaml``,
checks both exactly as the nodes will, and prints the cast's length in seconds. Bad input
exits with status 2 and the reason, before anything has started.
"""

import argparse
import os
import shutil
import sys

from ..core.settings import SettingsError
from ..core.trajectory import CastPlanError
from ..core.trajectory import Trajectory
from ..io.params import check_nodes
from ..io.params import collect_parameters
from ..io.params import config_dir
from ..io.params import load_cast
from ..io.params import NODE_KEY
from ..io.params import NODE_SETTINGS
from ..io.params import node_settings
from ..io.params import render_parameter_file


def prepare(out, cast=None, params=(), overrides=(), start_delay=None):
    """
    Write ``out/params.yaml`` (and ``out/cast.yaml``); return the cast's length, s (0 if none).

    Raises
    ------
    SettingsError, CastPlanError
        For a parameter or cast the nodes would refuse.

    """
    files = [os.path.join(config_dir(), 'tether_mpc.yaml')] + list(params)
    extra = list(overrides)
    os.makedirs(out, exist_ok=True)
    duration = 0.0
    if cast:
        cast_copy = os.path.abspath(os.path.join(out, 'cast.yaml'))
        if os.path.abspath(cast) != cast_copy:
            try:
                shutil.copyfile(cast, cast_copy)
            except OSError as error:
                raise CastPlanError(f'cannot read cast plan {cast}: {error.strerror}') from None
        extra.append(f'trajectory_publisher.cast_file={cast_copy}')
    if start_delay is not None:
        extra.append(f'trajectory_publisher.start_delay={float(start_delay)!r}')
    merged = collect_parameters(files, extra)
    check_nodes(merged)
    for node in NODE_SETTINGS:
        node_settings(merged, node)
    if cast:
        duration = Trajectory.from_settings(
            load_cast(cast), node_settings(merged, 'trajectory_publisher')).duration
    with open(os.path.join(out, 'params.yaml'), 'w', encoding='utf-8') as stream:
        stream.write('# Parameters of this run: the defaults, the --params files, the --set '
                     'values.\n')
        stream.write(render_parameter_file(merged, node_key=NODE_KEY))
    return duration


def main(argv=None):
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.prepare',
                                     description='Check and write the parameters of one run.')
    parser.add_argument('--out', required=True, help='run folder')
    parser.add_argument('--cast', help='cast plan YAML file')
    parser.add_argument('--params', action='append', default=[], help='parameter file')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE')
    parser.add_argument('--start-delay', type=float, help='seconds before the cast starts')
    args = parser.parse_args(argv)
    try:
        duration = prepare(args.out, args.cast, args.params, args.set, args.start_delay)
    except (SettingsError, CastPlanError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'{duration:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
