"""The README and docs/ document what the code declares (names are part of the product)."""

from pathlib import Path
import re

from drivetrain_sim.core import parameters as P

REPO = Path(__file__).resolve().parents[2]
README = (REPO / 'README.md').read_text(encoding='utf-8')
INTERFACE = (REPO / 'docs' / 'interface.md').read_text(encoding='utf-8')


def test_every_parameter_is_in_the_parameter_table():
    """Each declared parameter has a row of the parameter table in docs/interface.md."""
    missing = [name for name in P.SPECS if f'| `{name}` |' not in INTERFACE]
    assert not missing


def test_every_topic_and_service_is_in_the_readme_and_the_interface_table():
    """Every topic and service the node declares is in the README's glance and docs' table."""
    for name in ('engine/torque', 'engine/throttle', 'drivetrain/joint_states',
                 'drivetrain/shaft_torque', 'drivetrain/absorber_torque',
                 'drivetrain/absorber_state', 'drivetrain/vehicle_speed', '/diagnostics',
                 '/clock', 'drivetrain/reset'):
        assert f'`{name}`' in README, name
        assert f'| `{name}` |' in INTERFACE, name


def _links(path):
    text = path.read_text(encoding='utf-8')
    return [(path, target) for target in re.findall(r'\]\(([^)#\s]+)(?:#[^)]*)?\)', text)
            if '://' not in target]


def test_every_relative_link_of_the_docs_points_at_a_file_of_the_repository():
    """README.md, docs/*.md and benchmarks/README.md link only to files that exist."""
    pages = [REPO / 'README.md', REPO / 'benchmarks' / 'README.md',
             *sorted((REPO / 'docs').glob('*.md'))]
    links = [link for page in pages for link in _links(page)]
    assert len(links) > 20
    broken = [(str(p.relative_to(REPO)), t) for p, t in links if not (p.parent / t).exists()]
    assert not broken


def test_nothing_cites_a_file_outside_the_repository():
    """No source, test, config or doc cites design.md (it is not in the repository)."""
    files = [p for folder in ('drivetrain_sim', 'test', 'config', 'docs', 'benchmarks', 'tools')
             for p in (REPO / folder).rglob('*') if p.suffix in ('.py', '.md', '.yaml', '.c')
             and p != Path(__file__).resolve()] + [REPO / 'README.md']
    assert len(files) > 50
    cited = [str(p.relative_to(REPO)) for p in files
             if 'design.md' in p.read_text(encoding='utf-8')]
    assert not cited
