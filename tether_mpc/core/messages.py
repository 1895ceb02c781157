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
The ``controller_status`` and ``command_result`` messages: their fields, built in one place.

Both are JSON objects in ``std_msgs/String``; their schemas, with the other JSON messages',
are ``tether_mpc/schemas/*.json`` (README, "JSON messages").
"""


def controller_status(state, mode, steps, solves, command_hz, model_gain, gain_frozen,
                      heave_compensation, heave=None):
    """
    Return the ``controller_status`` message (a dict).

    Parameters
    ----------
    state : str
        The controller's state (``running``, ``no depth``, ...).
    mode : str
        ``dmc`` or ``paper``.
    steps : int
        Control steps so far.
    solves : dict
        How the steps were solved: ``qp``, ``fallback``, ``unconstrained`` counts.
    command_hz : float
        The pulse rate last commanded, Hz.
    model_gain : float
        The model's depth per pulse now, m/pulse.
    gain_frozen : bool
        Whether the gain estimate is held (or there is none).
    heave_compensation : bool
        Whether the heave is being compensated.
    heave : float, optional
        The estimated heave, m, when heave compensation is configured.

    """
    status = {'state': str(state), 'mode': str(mode), 'steps': int(steps),
              'qp_solves': int(solves['qp']), 'qp_fallbacks': int(solves['fallback']),
              'unconstrained': int(solves['unconstrained']), 'command_hz': float(command_hz),
              'model_gain_m_per_pulse': float(model_gain), 'gain_frozen': bool(gain_frozen),
              'heave_compensation': bool(heave_compensation)}
    if heave is not None:
        status['heave_m'] = float(heave)
    return status


def command_result(node, command, accepted, reason, count, **fields):
    """Return the ``command_result`` message (a dict): the answer to one command."""
    return {'node': str(node), 'command': str(command), 'accepted': bool(accepted),
            'reason': str(reason), 'count': int(count), **fields}


__all__ = ['command_result', 'controller_status']
