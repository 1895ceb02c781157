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
Copyright and licence headers.

On a ROS 2 install this is ament_copyright's check. Its package is not on PyPI, so where it is
missing the same rule is checked directly: every Python file starts with a copyright line and
the Apache-2.0 notice.
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTICE = 'Licensed under the Apache License, Version 2.0'


def _python_files():
    for folder in ('tether_mpc', 'test', 'benchmarks'):
        yield from sorted((ROOT / folder).rglob('*.py'))
    yield ROOT / 'setup.py'


def _firmware_files():
    for pattern in ('*.c', '*.cpp', '*.h', '*.ino', 'Makefile'):
        yield from sorted((ROOT / 'firmware').rglob(pattern))


@pytest.mark.copyright
@pytest.mark.linter
def test_copyright():
    try:
        from ament_copyright.main import main
    except ImportError:
        missing = []
        for path in [*_python_files(), *_firmware_files()]:
            head = path.read_text(encoding='utf-8')[:1200]
            comment = '# ' if path.suffix == '.py' or path.name == 'Makefile' else '// '
            if not (head.startswith(comment + 'Copyright ') and NOTICE in head):
                missing.append(str(path.relative_to(ROOT)))
        assert not missing, 'files without the copyright and licence header: ' + \
            ', '.join(missing)
    else:
        rc = main(argv=['.', 'test'])
        assert rc == 0, 'Found errors'
