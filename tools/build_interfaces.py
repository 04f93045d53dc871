#!/usr/bin/env python3
"""
Build the interface packages of interfaces/ into a prefix (the venv by default).

Usage (from the checkout; `make venv` runs it)::

    .venv/bin/python tools/build_interfaces.py            # into sys.prefix
    .venv/bin/python tools/build_interfaces.py --mend-only

The ROS 2 wheels from PyPI (ament_cmake, rosidl_default_generators and their
companions, requirements.txt) build an ament_cmake interface package with
CMake and the C compiler of the machine. Two things in them need mending
first, and this script does both (docs/environment.md):

- each message wheel's exported CMake target
  `share/PKG/cmake/export_PKG__rosidl_generator_pyExport.cmake` names the
  include directories of the machine the wheels were built on (its Python's
  `include/python3.11` and numpy's `_core/include` below it); CMake refuses
  an imported target whose include directory does not exist, so every such
  directory that is missing here is replaced by this Python's
  (`sysconfig.get_paths()['include']`) or this numpy's (`numpy.get_include()`);
- `ament_package` is a wheel of its own (requirements.txt pins it).

Each package is then configured, built and installed with plain CMake
(Ninja when it is there) into the prefix, its C and Python code only
(`-DPYTHON_ONLY=ON`: the CMakeLists.txt drop the C++ generators, which
rclpy does not use and which took half the compile time; --with-cpp keeps
them), as `colcon build --merge-install`
would: its Python modules land in the prefix's site-packages, its libraries
in `lib/` (the ROS wheels' start-up hook puts the venv's `lib/` on the
library path) and its ament index entry in `share/`, so with
AMENT_PREFIX_PATH set to the venv (as the Makefile does) rclpy finds the
types with nothing sourced. A package the prefix's ament index already has
from elsewhere (an apt ROS install's simulation_interfaces) is not built a
second time: see --force.
"""

import argparse
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import sysconfig
import time

REPO = Path(__file__).resolve().parents[1]
INTERFACES = REPO / 'interfaces'
#: In build order.
PACKAGES = ('simulation_interfaces', 'drivetrain_sim_interfaces')
#: The export files whose include directories name the wheels' build machine.
EXPORT_GLOB = 'share/*/cmake/export_*__rosidl_generator_pyExport.cmake'
_INCLUDES = re.compile(r'(INTERFACE_INCLUDE_DIRECTORIES\s+")([^"]*)(")')


def _replacement(entry, python_include, numpy_include):
    """Return this machine's directory for a missing include entry, or the entry."""
    if not entry or os.path.isdir(entry):
        return entry
    normalized = entry.replace('\\', '/')
    if re.search(r'/numpy/(_core|core)/include$', normalized):
        return numpy_include
    if re.search(r'/include/python3\.\d+$', normalized):
        return python_include
    return entry


def mend_exports(prefix):
    """
    Point the message wheels' exported Python include directories at this machine's.

    Returns the paths changed. Idempotent: an entry that exists is kept.
    Raises SystemExit naming the file when an entry is missing and is
    neither a Python nor a numpy include directory.
    """
    import numpy
    python_include = sysconfig.get_paths()['include']
    numpy_include = numpy.get_include()
    for path in (python_include, numpy_include):
        if not os.path.isdir(path):
            raise SystemExit(f'build_interfaces: {path} is missing: the Python headers '
                             '(python3.11-dev) are needed to build interface packages')
    changed = []
    for path in sorted(Path(prefix).glob(EXPORT_GLOB)):
        text = path.read_text()

        def fix(match):
            entries = [_replacement(e, python_include, numpy_include)
                       for e in match.group(2).split(';')]
            return match.group(1) + ';'.join(entries) + match.group(3)
        mended = _INCLUDES.sub(fix, text)
        for entries in _INCLUDES.findall(mended):
            missing = [e for e in entries[1].split(';') if e and not os.path.isdir(e)]
            if missing:
                raise SystemExit(f'build_interfaces: {path} names {missing[0]}, which is '
                                 'missing and is no Python or numpy include directory')
        if mended != text:
            path.write_text(mended)
            changed.append(path)
    return changed


def registered_elsewhere(package, prefix):
    """Return the ament prefix outside `prefix` that already has `package`, or None."""
    for entry in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if not entry or os.path.realpath(entry) == os.path.realpath(prefix):
            continue
        if (Path(entry) / 'share' / 'ament_index' / 'resource_index' / 'packages'
                / package).exists():
            return entry
    return None


def build(package, prefix, build_base, jobs, python_only=True):
    """Configure, build and install one package of interfaces/ with CMake (C and Python)."""
    source = INTERFACES / package
    build_dir = Path(build_base) / package
    cmake = shutil.which('cmake')
    if cmake is None:
        raise SystemExit('build_interfaces: cmake not found on PATH: install CMake '
                         '(3.16 or newer) and a C compiler')
    configure = [cmake, '-S', str(source), '-B', str(build_dir),
                 f'-DCMAKE_INSTALL_PREFIX={prefix}', f'-DCMAKE_PREFIX_PATH={prefix}',
                 f'-DPython3_EXECUTABLE={sys.executable}', '-DBUILD_TESTING=OFF',
                 '-DCMAKE_BUILD_TYPE=Release', f'-DPYTHON_ONLY={"ON" if python_only else "OFF"}']
    if shutil.which('ninja') and not (build_dir / 'Makefile').exists():
        configure += ['-G', 'Ninja']
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        p for p in [str(prefix), env.get('AMENT_PREFIX_PATH', '')] if p)
    for cmd in (configure,
                [cmake, '--build', str(build_dir), '--parallel', str(jobs)],
                [cmake, '--install', str(build_dir)]):
        done = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, check=False)
        if done.returncode != 0:
            sys.stdout.write(done.stdout[-6000:])
            raise SystemExit(f'build_interfaces: {package}: `{" ".join(cmd[:2])} ...` failed '
                             f'(exit {done.returncode}); the end of its output is above')


def main(argv=None):
    """Mend the wheels' exports, then build and install each package; 0 on success."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--prefix', default=sys.prefix,
                        help='install prefix and ament prefix of the ROS wheels '
                             '(default: this Python\'s, the venv)')
    parser.add_argument('--build-base', default=None,
                        help='where the CMake build trees go (default: PREFIX/build/interfaces)')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1)
    parser.add_argument('--mend-only', action='store_true',
                        help='only point the wheels\' exports at this Python and numpy')
    parser.add_argument('--with-cpp', action='store_true',
                        help='generate the C++ code too (rclpy needs only C and Python; '
                             'C++ doubles the compile time)')
    parser.add_argument('--force', action='store_true',
                        help='build a package even when another ament prefix has it')
    args = parser.parse_args(argv)
    prefix = Path(args.prefix).resolve()
    for path in mend_exports(prefix):
        print(f'mended {path.relative_to(prefix)}')
    if args.mend_only:
        return 0
    build_base = Path(args.build_base or prefix / 'build' / 'interfaces')
    for package in PACKAGES:
        other = registered_elsewhere(package, prefix)
        if other and not args.force:
            print(f'{package}: found in {other}; using it (--force builds this one too)')
            continue
        start = time.monotonic()
        build(package, prefix, build_base, args.jobs, python_only=not args.with_cpp)
        print(f'{package}: built and installed into {prefix} in '
              f'{time.monotonic() - start:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
