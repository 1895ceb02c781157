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


"""A run folder's figure: the run on ROS 2, and optionally the same cast offline."""

from .plotting import plot_runs
from .sim import simulate


def plot_run_folder(folder, path=None, offline=False, title=None):
    """
    Plot a run folder written by ``scripts/run_cast.sh`` (samples.csv, params.yaml, cast.yaml).

    Parameters
    ----------
    folder : str
        The run folder.
    path : str, optional
        Output PNG; default ``folder/run.png``.
    offline : bool
        Also draw the offline simulator's run of the same cast and parameters.
    title : str, optional
        Figure title; default the folder's name.

    Returns
    -------
    str
        The PNG written.

    """
    import os

    from ..core.dmc import DmcSettings
    from ..core.settings import WinchLimits
    from ..io.runs import read_samples
    from ..io.params import collect_parameters
    from ..io.params import load_cast
    from ..io.params import node_settings

    parameters = collect_parameters([os.path.join(folder, 'params.yaml')])
    limit = node_settings(parameters, 'stepper_pfm')[WinchLimits].max_pulse_rate
    run = read_samples(os.path.join(folder, 'samples.csv'), limit)
    label = node_settings(parameters, 'dmc_controller')[DmcSettings].mode
    runs = [(f'{label} on ROS 2', run)]
    if offline:
        runs.append((f'{label} offline', simulate(load_cast(os.path.join(folder, 'cast.yaml')),
                                                  parameters)))
    path = path or os.path.join(folder, 'run.png')
    plot_runs(runs, path, title=title or os.path.basename(os.path.abspath(folder)))
    return path


def main(argv=None):
    """``python -m tether_mpc.tools.run_figure RUN_DIR [--out FILE.png] [--offline]``."""
    import argparse
    parser = argparse.ArgumentParser(prog='python -m tether_mpc.tools.run_figure',
                                     description='Plot a run folder of scripts/run_cast.sh.')
    parser.add_argument('folder')
    parser.add_argument('--out', help='PNG to write (default RUN_DIR/run.png)')
    parser.add_argument('--title', help='figure title')
    parser.add_argument('--offline', action='store_true',
                        help='overlay the offline simulation of the same cast and parameters')
    args = parser.parse_args(argv)
    try:
        print(plot_run_folder(args.folder, args.out, args.offline, args.title))
    except (ValueError, OSError) as error:  # settings and plan errors are ValueErrors
        import sys

        from ..core.settings import shorten
        print(f'error: {shorten(error, 200)}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
