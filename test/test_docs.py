"""
The documentation stands on its own, and its interface tables match the code.

docs/interfaces.md lists every parameter, message field and executable in tables whose first
column names one item in backticks. The truth they are compared with is the code: the parameter
schemas, the generated vdi_msgs classes and the packages' setup.py entry points.
"""

import ast
import pathlib
import re

import pytest
from vdi_common.schema import SHARED_PARAMETERS
from vdi_controller.parameters import CONTROLLER_SCHEMA
from vdi_estimator.parameters import ESTIMATOR_SCHEMA
import vdi_msgs.msg
import vdi_msgs.srv
from vdi_sim.parameters import SIM_SCHEMA

ROOT = pathlib.Path(__file__).resolve().parents[1]
INTERFACES = ROOT / 'docs' / 'interfaces.md'
DOCUMENTS = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
# The spec folder exists on the development machine only: no published page may point there.
MACHINE_LOCAL = ('../shared', 'shared/spec')
SCHEMAS = {'vdi_sim': SIM_SCHEMA, 'vdi_estimator': ESTIMATOR_SCHEMA,
           'vdi_controller': CONTROLLER_SCHEMA}
SHARED = {row.name: row for row in SHARED_PARAMETERS}
RULE = re.compile(r'^\|(\s*:?-+:?\s*\|)+$')
CELL_SEPARATOR = re.compile(r'(?<!\\)\|')   # '\|' is a '|' inside a cell
QUOTED = re.compile(r'`([^`]*)`')


def subsections(text, level):
    """Return {heading: body} of the headings of this level; a body ends at the next heading."""
    headings = list(re.finditer(rf'^(#{{1,{level}}}) (.*)$', text, re.MULTILINE))
    ends = [heading.start() for heading in headings[1:]] + [len(text)]
    return {heading.group(2).strip(): text[heading.end():end]
            for heading, end in zip(headings, ends) if len(heading.group(1)) == level}


def section(title):
    """Return the body of the level-2 section of docs/interfaces.md whose title starts so."""
    found = [body for heading, body in subsections(INTERFACES.read_text(), 2).items()
             if heading.startswith(title)]
    assert len(found) == 1, f'docs/interfaces.md needs one section "## {title}..."'
    return found[0]


def tables(body):
    """Return [(header cells, [row cells])] of the markdown tables in body."""
    lines = [line.strip() for line in body.splitlines()]
    result = []
    for number, line in enumerate(lines):
        if not line.startswith('|') or RULE.match(line):
            continue
        cells = [cell.strip() for cell in CELL_SEPARATOR.split(line[1:-1])]
        if number + 1 < len(lines) and RULE.match(lines[number + 1]):
            result.append((cells, []))
        else:
            result[-1][1].append(cells)
    return result


def named_rows(heading, body):
    """Return {name: {column: cell}} of the tables in body; each row names one item first."""
    rows = {}
    for header, table in tables(body):
        for cells in table:
            names = QUOTED.findall(cells[0])
            assert len(names) == 1, f'{heading}: a row must name one `item` first: {cells[0]!r}'
            assert names[0] not in rows, f'{heading}: `{names[0]}` is listed twice'
            rows[names[0]] = dict(zip(header, cells))
    return rows


def documented(title):
    """Return {first word of a level-3 heading, unquoted: its named rows} of a section."""
    return {heading.split()[0].strip('`'): named_rows(heading, body)
            for heading, body in subsections(section(title), 3).items()}


def parameter_tables():
    """Return the parameter tables by node, 'Shared' for the parameters of several nodes."""
    return documented('Parameters')


def expected_parameters():
    """Return {table: {name: schema row}}: shared rows once, each node's other rows."""
    expected = {'Shared': SHARED}
    for node, schema in SCHEMAS.items():
        expected[node] = {row.name: row for row in schema.rows if row.name not in SHARED}
    return expected


def compare(kind, table, expected, found):
    """Assert that the documented names of a table are exactly the expected ones."""
    missing = sorted(set(expected) - set(found))
    unknown = sorted(set(found) - set(expected))
    assert not missing and not unknown, (
        f'docs/interfaces.md, {table}: {kind} missing {missing}, not in the code {unknown}')


def test_parameter_tables_name_every_schema_parameter_and_no_other():
    found = parameter_tables()
    expected = expected_parameters()
    assert set(found) == set(expected)
    for table, rows in expected.items():
        compare('parameters', table, rows, found[table])


def shown_value(cell):
    """Return the value a default cell shows in backticks: true/false, a Python literal or text."""
    (literal,) = QUOTED.findall(cell)
    if literal in ('true', 'false'):
        return literal == 'true'
    try:
        return ast.literal_eval(literal)
    except (ValueError, SyntaxError):
        return literal   # a string such as torque


def kinds(value):
    """Return the type of a value, element by element for lists (ROS tells 1 from 1.0)."""
    return [type(v) for v in value] if isinstance(value, list) else type(value)


@pytest.mark.parametrize('table', sorted(expected_parameters()))
def test_parameter_defaults_and_access_are_the_schema_ones(table):
    rows = parameter_tables()[table]
    for name, row in expected_parameters()[table].items():
        if name not in rows:
            continue   # reported by the test above
        cells = rows[name]
        shown = shown_value(cells['default'])
        assert (shown, kinds(shown)) == (row.default, kinds(row.default)), \
            f'{table} `{name}`: default {cells["default"]}, the schema has {row.default!r}'
        if table != 'Shared':   # read-only in one node, dynamic in others: said in words
            access = 'read-only' if row.read_only else 'dynamic'
            assert cells['access'] == access, f'{table} `{name}`: access is {access}'


def constants(message_type):
    """Return the names of the constants of a generated message class."""
    return {name for name in dir(message_type) if name.isupper() and not name.startswith('_')
            and isinstance(getattr(message_type, name), int)}


def message_names(message_type):
    """Return the field and constant names of a generated message class."""
    return set(message_type.get_fields_and_field_types()) | constants(message_type)


def public_types(module):
    """Return {name: class} of the generated interfaces of a vdi_msgs module."""
    return {name: getattr(module, name) for name in dir(module)
            if not name.startswith('_') and isinstance(getattr(module, name), type)}


def test_message_tables_name_every_field_and_constant_and_no_other():
    found = documented('Messages')
    expected = {name: message_names(cls) for name, cls in public_types(vdi_msgs.msg).items()}
    assert set(found) == set(expected)
    for name, names in expected.items():
        compare('fields', name, names, found[name])


def test_service_tables_name_every_request_and_response_field():
    found = documented('Services')
    expected = {name: message_names(cls.Request) | message_names(cls.Response)
                for name, cls in public_types(vdi_msgs.srv).items()
                if hasattr(cls, 'Request')}   # not ResetSim_Request and the like
    assert set(found) == set(expected)
    for name, names in expected.items():
        compare('fields', name, names, found[name])


def entry_points():
    """Return {package: console script names} from the packages' setup.py."""
    return {path.parent.name: set(re.findall(r"'(\w+) = [\w.]+:main'", path.read_text()))
            for path in sorted((ROOT / 'src').glob('*/setup.py'))}


def test_every_executable_is_listed_with_its_package():
    rows = named_rows('Packages and executables', section('Packages and executables'))
    for package, scripts in entry_points().items():
        assert package in rows, f'package `{package}` is not listed'
        listed = set(QUOTED.findall(rows[package]['executables']))
        assert scripts <= listed, f'`{package}`: executables {sorted(scripts - listed)} missing'


@pytest.mark.parametrize('path', DOCUMENTS, ids=lambda path: path.name)
def test_no_page_points_to_the_machine_local_spec(path):
    text = path.read_text()
    for marker in MACHINE_LOCAL:
        assert marker not in text, f'{path.name} mentions {marker}'
