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

"""The one JSON reader of text messages: an object within its bound, or a reason."""

import pytest
from tether_mpc.core.json_text import json_object


def test_an_object_is_returned_as_it_came():
    assert json_object('{"a": [1, 2.5, "x"]}', 'thing', 100) == {'a': [1, 2.5, 'x']}


@pytest.mark.parametrize('text, reason', [
    (None, 'thing must be text'),
    ('{"a": 1}' + ' ' * 100, r'thing too long \(108 > 100 characters\)'),
    ('[' * 90, 'thing is not JSON'),
    ('{"a": ', 'thing is not JSON'),
    ('"text"', 'thing must be a JSON object'),
    ('NaN', 'thing must be a JSON object'),
])
def test_anything_else_is_refused_with_a_short_reason(text, reason):
    with pytest.raises(ValueError, match=reason):
        json_object(text, 'thing', 100)
