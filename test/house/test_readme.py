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


def test_every_document_the_project_cites_is_in_the_repository():
    """
    Every .md file named in a source, test, config, example or doc is a file of the repository.

    A design note kept beside the checkout, or a path climbing out of it, is what a
    user who cloned the repository does not have: the code must cite docs/ instead.
    """
    tracked = [p for p in REPO.rglob('*') if '.venv' not in p.parts and '.git' not in p.parts]
    names = {p.name for p in tracked if p.suffix == '.md'}
    files = [p for folder in ('drivetrain_sim', 'test', 'config', 'docs', 'benchmarks', 'tools',
                              'examples', 'launch')
             for p in (REPO / folder).rglob('*') if p.suffix in ('.py', '.md', '.yaml', '.c')]
    files.append(REPO / 'README.md')
    assert len(files) > 100
    cited = {(str(p.relative_to(REPO)), name) for p in files
             for name in re.findall(r'([\w./-]+\.md)\b', p.read_text(encoding='utf-8'))}
    assert len(cited) > 30 and any(n.endswith('interface.md') for _, n in cited)
    missing = sorted((f, n) for f, n in cited if Path(n).name not in names)
    assert not missing
    outside = sorted((f, n) for f, n in cited if n.startswith('../')
                     and not (REPO / f).parent.joinpath(n).resolve().is_relative_to(REPO))
    assert not outside
