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

"""Board polling: serve a node's serial link and warn of its faults."""


def poll_board(node, link, board):
    """
    Serve a serial link; warn (throttled, on ``node``) of its faults; return its messages.

    Parameters
    ----------
    node : SettingsNode
        The node the board belongs to (its ``warnings`` throttle the faults).
    link : tether_mpc.io.serial_link.SerialLink
        The board's link.
    board : str
        The board's name, for the warnings.

    """
    messages, faults = link.poll()
    for kind, text in faults:
        node.warnings.warn(kind, f'{board}: {text}')
    return messages
