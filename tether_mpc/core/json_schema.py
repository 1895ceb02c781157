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
A small JSON Schema validator: the keywords the package's message schemas use, and no others.

The schemas of the JSON-in-``std_msgs/String`` messages (``tether_mpc/schemas/``) are JSON
Schema 2020-12 that any validator reads; this checks them without a third-party package.
:data:`KEYWORDS` are the keywords it knows, and :func:`check_schema` refuses a schema with any
other, so none is silently ignored. ``integer`` is a JSON number written without a fraction
(a Python ``int``), as the parsers read it; ``number`` any finite number; booleans are neither.
"""

import math

# Annotations (no effect on validity) and the assertions and applicators supported.
ANNOTATIONS = ('$schema', '$id', '$comment', 'title', 'description')
KEYWORDS = ANNOTATIONS + (
    'type', 'enum', 'const', 'minimum', 'maximum', 'exclusiveMinimum', 'maxLength', 'items',
    'properties', 'required', 'additionalProperties', 'dependentRequired', 'allOf', 'if',
    'then', 'else')
TYPES = ('object', 'array', 'string', 'number', 'integer', 'boolean', 'null')


def _is_type(value, name):
    if name == 'object':
        return isinstance(value, dict)
    if name == 'array':
        return isinstance(value, list)
    if name == 'string':
        return isinstance(value, str)
    if name == 'boolean':
        return isinstance(value, bool)
    if name == 'null':
        return value is None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if name == 'integer':
        return isinstance(value, int)
    return math.isfinite(value)


def check_schema(schema, where='#'):
    """
    Raise ValueError if ``schema`` uses a keyword or a type this validator does not know.

    Parameters
    ----------
    schema : dict or bool
        A schema (``properties``, ``items``, ``if`` ... hold schemas in turn).
    where : str, optional
        Its JSON pointer, for the reason.

    """
    if isinstance(schema, bool):
        return
    if not isinstance(schema, dict):
        raise ValueError(f'{where}: a schema must be an object or a boolean')
    unknown = sorted(set(schema) - set(KEYWORDS))
    if unknown:
        raise ValueError(f'{where}: unsupported keyword(s) {", ".join(unknown)}')
    kinds = schema.get('type', [])
    for kind in [kinds] if isinstance(kinds, str) else kinds:
        if kind not in TYPES:
            raise ValueError(f'{where}: unknown type {kind!r}')
    for name, sub in schema.get('properties', {}).items():
        check_schema(sub, f'{where}/properties/{name}')
    for key in ('items', 'if', 'then', 'else', 'additionalProperties'):
        if key in schema:
            check_schema(schema[key], f'{where}/{key}')
    for index, sub in enumerate(schema.get('allOf', [])):
        check_schema(sub, f'{where}/allOf/{index}')


def errors(value, schema, where=''):
    """
    Return why ``value`` does not satisfy ``schema``: a list of reasons, empty if it does.

    Each reason starts with the JSON pointer of the part of ``value`` it is about.
    """
    if schema is True:
        return []
    if schema is False:
        return [f'{where or "/"}: not allowed']
    found = []
    at = where or '/'
    kinds = schema.get('type')
    if kinds is not None:
        kinds = [kinds] if isinstance(kinds, str) else kinds
        if not any(_is_type(value, kind) for kind in kinds):
            return [f'{at}: {value!r:.40} is not of type {" or ".join(kinds)}']
    if 'enum' in schema and not any(_equal(value, option) for option in schema['enum']):
        found.append(f'{at}: {value!r:.40} is not one of {schema["enum"]}')
    if 'const' in schema and not _equal(value, schema['const']):
        found.append(f'{at}: {value!r:.40} is not {schema["const"]!r}')
    if _is_type(value, 'number'):
        if 'minimum' in schema and value < schema['minimum']:
            found.append(f'{at}: {value!r} is below the minimum {schema["minimum"]}')
        if 'maximum' in schema and value > schema['maximum']:
            found.append(f'{at}: {value!r} is above the maximum {schema["maximum"]}')
        if 'exclusiveMinimum' in schema and value <= schema['exclusiveMinimum']:
            found.append(f'{at}: {value!r} is not above {schema["exclusiveMinimum"]}')
    if isinstance(value, str) and 'maxLength' in schema and len(value) > schema['maxLength']:
        found.append(f'{at}: longer than {schema["maxLength"]} characters')
    if isinstance(value, list) and 'items' in schema:
        for index, item in enumerate(value):
            found += errors(item, schema['items'], f'{where}/{index}')
    if isinstance(value, dict):
        found += _object_errors(value, schema, where)
    for sub in schema.get('allOf', []):
        found += errors(value, sub, where)
    if 'if' in schema:
        branch = 'then' if not errors(value, schema['if'], where) else 'else'
        if branch in schema:
            found += errors(value, schema[branch], where)
    return found


def _object_errors(value, schema, where):
    found = []
    at = where or '/'
    for name in schema.get('required', []):
        if name not in value:
            found.append(f'{at}: {name} is required')
    for name, needs in schema.get('dependentRequired', {}).items():
        if name in value:
            found += [f'{at}: {need} is required with {name}' for need in needs
                      if need not in value]
    properties = schema.get('properties', {})
    for name, item in value.items():
        if name in properties:
            found += errors(item, properties[name], f'{where}/{name}')
        elif 'additionalProperties' in schema:
            found += errors(item, schema['additionalProperties'], f'{where}/{name}')
    return found


def _equal(a, b):
    # JSON equality: true is not 1, 1 is 1.0.
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a == b
    return a == b


def validate(value, schema):
    """Raise ValueError, with every reason, if ``value`` does not satisfy ``schema``."""
    found = errors(value, schema)
    if found:
        raise ValueError('; '.join(found))


__all__ = ['check_schema', 'errors', 'validate']
