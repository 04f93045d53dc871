"""
What a benchmark run measured, kept as JSON beside the scripts.

Every benchmark collects its goals (a verdict each) and its headline figures
in a Results and writes them to ``benchmarks/results/<benchmark>.json`` when
it runs whole (``make bench``); ``benchmarks/report.py`` turns the latest
files into the table of docs/performance.md, so that table is never pasted by
hand. A smoke run (``--smoke``, what the test suite runs) writes only where
``--results DIR`` tells it, never over the committed results.
"""

import datetime
import json
import os
from pathlib import Path
import platform
import subprocess

RESULTS = Path(__file__).resolve().parent / 'results'
REPO = RESULTS.parent.parent


def machine():
    """Describe this machine and the versions that decide the figures."""
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            model = next((line.split(':', 1)[1].strip() for line in stream
                          if line.startswith('model name')), platform.processor())
    except OSError:
        model = platform.processor()
    from importlib.metadata import PackageNotFoundError, version
    versions = {}
    for name in ('numpy', 'scipy', 'ros-rclpy', 'mcap', 'rerun-sdk'):
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return {'platform': platform.platform(), 'cpu': model, 'cpus': os.cpu_count(),
            'usable_cpus': len(os.sched_getaffinity(0)),
            'load_average_1min': round(os.getloadavg()[0], 2),
            'python': platform.python_version(), 'versions': versions}


def commit():
    """Return the checkout's commit, with '+dirty' when it has uncommitted changes."""
    def git(*args):
        return subprocess.run(['git', *args], cwd=REPO, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    try:
        head = git('rev-parse', '--short=12', 'HEAD')
        dirty = git('status', '--porcelain', '--untracked-files=no')
    except (OSError, subprocess.SubprocessError):
        return None
    return (head + '+dirty' if dirty else head) or None


class Results:
    """The goals and figures of one benchmark run."""

    def __init__(self, benchmark, mode):
        self.benchmark = benchmark
        self.mode = mode
        self.goals = []
        self.figures = []

    def goal(self, text, met, measured=None, target=None):
        """Record a goal's verdict; return 'MET' or 'MISSED' for the printed line."""
        verdict = 'MET' if met else 'MISSED'
        self.goals.append({'goal': text, 'measured': measured, 'target': target,
                           'verdict': verdict})
        return verdict

    def figure(self, what, value):
        """Record a headline figure without a goal (its text as the table shows it)."""
        self.figures.append({'what': what, 'value': value})

    def as_dict(self):
        """Return the JSON document of this run."""
        return {'benchmark': self.benchmark, 'mode': self.mode,
                'date': datetime.datetime.now(datetime.timezone.utc).isoformat(
                    timespec='seconds'),
                'commit': commit(), 'machine': machine(),
                'goals': self.goals, 'figures': self.figures}

    def write(self, directory):
        """Write ``<directory>/<benchmark>.json`` and return its path."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f'{self.benchmark}.json'
        path.write_text(json.dumps(self.as_dict(), indent=1, ensure_ascii=False) + '\n',
                        encoding='utf-8')
        return path


def add_arguments(parser):
    """Add ``--smoke`` and ``--results DIR`` to a benchmark's parser."""
    parser.add_argument('--smoke', action='store_true',
                        help='every part on tiny sizes, in seconds: a check that it runs '
                             '(writes no results unless --results is given)')
    parser.add_argument('--results', metavar='DIR', default=None,
                        help='where to write <benchmark>.json (default: benchmarks/results/ '
                             'for a whole run, nowhere for --smoke or --quick)')


def mode(args, default_sizes):
    """Name the run: 'smoke', 'full' (the default sizes) or 'custom' (sizes given)."""
    return 'smoke' if args.smoke else 'full' if default_sizes else 'custom'


def save(results, args):
    """
    Write the results where --results says, else under RESULTS for a full run only.

    Print the path and return it, or return None: a smoke, quick or custom-sized
    run never replaces the committed results of a whole one.
    """
    directory = args.results
    if directory is None and results.mode == 'full':
        directory = RESULTS
    if directory is None:
        return None
    path = results.write(directory)
    print(f'results: {os.path.relpath(path)}')
    return path
