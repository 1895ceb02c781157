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

"""A repeated condition is logged when it starts and ends, with a count: bounded logs."""

import pytest
from tether_mpc.core.episodes import Episodes

HELD = 'safety: motor held: at the surface margin'


def test_a_condition_is_said_when_it_starts_and_when_it_ends_with_its_count():
    episodes = Episodes(quiet=10.0, summary=0.0)
    lines = episodes.seen('surface', HELD, 0.0)
    assert len(lines) == 1 and lines[0].startswith(HELD + ' (repeats are counted')
    for k in range(1, 50):
        assert episodes.seen('surface', HELD, k * 0.1) == []
    assert episodes.tick(14.8) == [] and episodes.active('surface')
    assert episodes.tick(14.9) == [f'{HELD}: ended, 50 time(s) over 5 s (none for 10 s)']
    assert not episodes.active('surface')
    assert episodes.seen('surface', HELD, 20.0)[0].startswith(HELD)  # a new episode


def test_an_idle_hour_at_the_surface_is_a_few_lines_not_one_every_2_s():
    # The controller asks to reel in about 10 times a second at the surface; each is held.
    episodes = Episodes(quiet=10.0, summary=3600.0)
    lines = []
    for k in range(36001):
        lines += episodes.seen('surface', HELD, k * 0.1)
    lines += episodes.tick(3600.0 + 10.0)
    assert len(lines) == 3  # started, the hour's summary, ended
    assert '36000 more time(s) in the last 3600 s' in lines[1]
    assert 'ended, 36001 time(s) over 3600 s' in lines[2]
    assert sum(len(line) + 1 for line in lines) < 400  # bytes, against ~120 kB before


def test_kinds_are_counted_apart_and_bad_settings_are_refused():
    episodes = Episodes(quiet=1.0, summary=0.0)
    episodes.seen('surface', 'a', 0.0)
    assert len(episodes.seen('bottom', 'b', 0.5)) == 1
    assert episodes.tick(1.2) == ['a: ended, 1 time(s) over 0 s (none for 1 s)']
    with pytest.raises(ValueError):
        Episodes(quiet=0.0)
