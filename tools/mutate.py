#!/usr/bin/env python3
"""
Mutation testing: core, described drivetrains, encoders, sweep table, C kernel (`make mutate`).

Usage (from the checkout, with the venv's Python)::

    .venv/bin/python tools/mutate.py                     # every module, every mutant
    .venv/bin/python tools/mutate.py --sample 40         # 40 mutants a module (seeded)
    .venv/bin/python tools/mutate.py --modules drivetrain_sim/core/loads.py --no-kernel
    .venv/bin/python tools/mutate.py --smoke             # seconds: what the suite runs

Python modules are mutated by cosmic-ray (requirements.txt says why it, not
mutmut), each against the fast tests that exercise it (MODULES: no DDS, most
telling first, `-x`): a mutant is killed when those tests fail or time out,
survives when they pass. The C kernel has no mutation tool here: KERNEL_MUTANTS
are hand-written edits of _kernel.c, each compiled in turn (setup.py build_ext)
and run against the kernel's tests.

Everything happens in a scratch copy of the checkout's tracked files (cosmic-ray
edits the files it mutates in place; a mutant left behind by a kill must not be
the checkout's), which the tests import first (`python -m pytest` from there).
It prints one line per module with its kill rate, every survivor's diff, and the
total; --json writes the same as a file. Survivors are killed by a new test or
listed as equivalent, with the reason, in docs/development.md.
"""

import argparse
import json
import os
from pathlib import Path
import random
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
PYTEST = [sys.executable, '-m', 'pytest', '-x', '-q', '-p', 'no:cacheprovider', '-m', 'not ros']

#: The pendulum's tests but its three run-ups of the small swing (7 s of the file's 20 s;
#: the linearized swing and the free rotor check the same order, in closed form).
_PENDULUM_TESTS = ['test/core/test_pendulum_by_hand.py', 'test/core/test_pendulum_kernel.py'] + [
    f'test/core/test_pendulum.py::{name}' for name in (
        'test_the_run_up_agrees_with_dop853_of_the_full_equations',
        'test_the_references_energy_balance_closes',
        'test_the_steppers_energy_balance_from_its_outputs',
        'test_the_stops_hold_the_swing',
        'test_a_bad_pendulum_is_one_line',
        'test_the_linearized_swing_is_at_the_order_sqrt_r_over_l_to_1e_6',
        'test_a_pendulum_on_a_free_rotor_has_the_closed_form_frequency',
        'test_the_campbell_diagram_of_the_pendulum_car_has_its_order_line',
        'test_a_pendulum_at_its_stops_is_reported_once_with_its_numbers')]

#: Each mutated module and the fast tests that must catch a change of it.
MODULES = {
    'drivetrain_sim/core/model.py': ['test/core/test_model.py', 'test/core/test_outputs.py',
                                     'test/core/test_simulator.py',
                                     'test/core/test_analysis.py'],
    'drivetrain_sim/core/simulator.py': ['test/core/test_outputs.py',
                                         'test/core/test_simulator.py',
                                         'test/core/test_kernel.py',
                                         'test/core/test_properties.py'],
    'drivetrain_sim/core/collocation.py': ['test/core/test_outputs.py',
                                           'test/core/test_simulator.py',
                                           'test/core/test_kernel.py'],
    'drivetrain_sim/core/inputs.py': ['test/core/test_inputs.py', 'test/files/test_scenario.py'],
    'drivetrain_sim/core/loads.py': ['test/core/test_outputs.py', 'test/core/test_kernel.py'],
    'drivetrain_sim/core/runtime.py': ['test/core/test_runtime.py', 'test/core/test_kernel.py',
                                       'test/files/test_scenario.py',
                                       'test/files/test_output_encoding.py'],
    'drivetrain_sim/core/offline.py': ['test/files/test_scenario.py'],
    'drivetrain_sim/files/cdr_encode.py': ['test/files/test_output_encoding.py'],
    'drivetrain_sim/files/output_encoding.py': ['test/files/test_output_encoding.py'],
    'drivetrain_sim/sweep/table.py': ['test/sweep/test_sweep_table.py'],
    # The described drivetrains: the element library, the chain and pendulum steps (the
    # Python references the kernel is held to), the hybrid modes, the driver's inputs and
    # the plausibility verdicts. A test id (file::name) keeps a slow file's list short.
    'drivetrain_sim/core/elements/assembly.py': ['test/core/test_assembly_by_hand.py',
                                                 'test/core/test_pendulum_steps_by_hand.py',
                                                 'test/core/test_chain.py',
                                                 'test/files/test_description.py'],
    'drivetrain_sim/core/elements/excitation.py': ['test/core/test_element_checks.py',
                                                   'test/core/test_chain_outputs_by_hand.py',
                                                   'test/core/test_chain_kernel.py',
                                                   'test/core/test_chain.py',
                                                   'test/files/test_description.py'],
    'drivetrain_sim/core/elements/pendulum.py': _PENDULUM_TESTS,
    'drivetrain_sim/core/elements/clutch.py': ['test/core/test_element_checks.py',
                                               'test/core/test_clutch_torque_sign.py',
                                               'test/core/test_clutch_backward_slip.py',
                                               'test/core/test_hybrid.py',
                                               'test/core/test_hybrid_kernel.py',
                                               'test/files/test_description_switching.py'],
    'drivetrain_sim/core/elements/elasto_backlash.py': [
        'test/core/test_hybrid.py', 'test/core/test_hybrid_kernel.py',
        'test/files/test_description_switching.py'],
    'drivetrain_sim/core/elements/gearbox.py': ['test/core/test_element_checks.py',
                                                'test/core/test_hybrid.py',
                                                'test/core/test_hybrid_schedule.py',
                                                'test/files/test_description_switching.py'],
    'drivetrain_sim/core/chain_step.py': ['test/core/test_order_table_kernel.py',
                                          'test/core/test_chain_outputs_by_hand.py',
                                          'test/core/test_chain_kernel.py',
                                          'test/core/test_chain.py'],
    'drivetrain_sim/core/pendulum_step.py': ['test/core/test_pendulum_steps_by_hand.py',
                                             *_PENDULUM_TESTS],
    'drivetrain_sim/core/chain_simulator.py': ['test/core/test_chain_outputs_by_hand.py',
                                               'test/core/test_chain.py',
                                               'test/core/test_chain_kernel.py',
                                               'test/core/test_chain_runtime.py'],
    'drivetrain_sim/core/hybrid_modes.py': ['test/core/test_clutch_backward_slip.py',
                                            'test/core/test_hybrid_lock.py',
                                            'test/core/test_hybrid.py',
                                            'test/core/test_hybrid_kernel.py',
                                            'test/core/test_hybrid_pendulum.py'],
    'drivetrain_sim/core/driver_inputs.py': [
        'test/core/test_driver_inputs.py',
        'test/core/test_hybrid.py::test_the_driver_s_clutch_and_gear_through_the_chain_runtime'],
    'drivetrain_sim/core/plausibility.py': [
        'test/core/test_plausibility_verdicts.py', 'test/core/test_plausibility_messages.py',
        'test/core/test_hybrid.py::'
        'test_a_clutch_past_its_slip_energy_limit_is_reported_once_with_its_numbers',
        'test/core/test_pendulum.py::'
        'test_a_pendulum_at_its_stops_is_reported_once_with_its_numbers'],
}

KERNEL = 'drivetrain_sim/core/_kernel.c'
KERNEL_TESTS = ['test/core/test_outputs.py', 'test/core/test_kernel.py']
#: (name, text of _kernel.c, its replacement): each text occurs once in the file.
KERNEL_MUTANTS = [
    ('aero drag v*v', 's[S_AERO] * v * fabs(v)', 's[S_AERO] * v * v'),
    ('rolling without tanh', 's[S_ROLLING] * tanh(v / s[S_RAMP])',
     's[S_ROLLING] * (v / s[S_RAMP])'),
    ('climbing force dropped', '\n        + s[S_CLIMBING];', ';'),
    ('load torque not through the ratio', 'return force * s[S_RATIO];', 'return force;'),
    ('rpm of the signed speed', 'double rpm = fabs(speed)', 'double rpm = (speed)'),
    ('map held at the first point beyond the end',
     'if (x >= xp[n - 1])\n        return fp[n - 1];',
     'if (x >= xp[n - 1])\n        return fp[0];'),
    ('map slope from the upper point', 'return slopes[lo] * (x - xp[lo]) + fp[lo];',
     'return slopes[lo] * (x - xp[lo + 1]) + fp[lo];'),
    ('excitation sign', 'u[0] = engine_torque(k, engine_speed) + s[S_AMPLITUDE] * cos_phase;',
     'u[0] = engine_torque(k, engine_speed) - s[S_AMPLITUDE] * cos_phase;'),
    # The paper kernel's loop (the chain kernel has one too: its stage line tells them apart).
    ('one iteration fewer', 'it < ITERATIONS; it++) {\n        double stage[2][3];\n'
     '        for (int i = 0; i < 2; i++) {\n            const double *e =',
     'it < ITERATIONS - 1; it++) {\n        double stage[2][3];\n'
     '        for (int i = 0; i < 2; i++) {\n            const double *e ='),
    ('absorber not held when disabled', 'if (s[S_ABSORBER] == 0.0) {',
     'if (s[S_ABSORBER] == 2.0) {'),
    ('no phase offset', 's[S_ORDER] * z[0] + s[S_PHASE_OFFSET];', 's[S_ORDER] * z[0];'),
    ('fault not flagged', 'if (!all_finite(k->z)) {\n            s[S_FAULT] = 1.0;',
     'if (!all_finite(k->z)) {\n            s[S_FAULT] = 0.0;'),
    ('last row not written', 'if (every == 0 && k->out != NULL && c < k->rows)',
     'if (every == 0 && k->out != NULL && c + 1 < k->rows)'),
]

#: Hand-listed mutants of one element's sign, by group: (tests, [(name, file, text, new)]).
#: Each text occurs once in its file; a mutant of a .c file is compiled before its tests.
HAND_MUTANTS = {
    # The pendulum absorbers' reaction on their hosts in pendulum_chain_step (and pd_reactions).
    'pendulum-kernel': (['test/core/test_pendulum_kernel.py', 'test/core/test_pendulum.py'], [
        ('pendulum reaction subtracted from the new state', KERNEL,
         'sum[r] += pw[r] * p[j][0] + pw[n2 + r] * p[j][1];',
         'sum[r] -= pw[r] * p[j][0] + pw[n2 + r] * p[j][1];'),
        ('pendulum reaction subtracted from the stage states', KERNEL,
         'v += sw[row] * p[j][0] + sw[n2 + row] * p[j][1];',
         'v -= sw[row] * p[j][0] + sw[n2 + row] * p[j][1];'),
        ("pendulum free torque against its host's start acceleration", KERNEL,
         'top[c] += e[PD_PER_MASS] * free_tau[j];', 'top[c] -= e[PD_PER_MASS] * free_tau[j];'),
        ("pendulum reaction against the engine's predicted acceleration", KERNEL,
         'if (host[j] == ie + 1)\n            acc_e += add;',
         'if (host[j] == ie + 1)\n            acc_e -= add;'),
    ]),
    # The slipping clutch's friction torque, in the Python and the compiled mode steps.
    'hybrid-clutch': (['test/core/test_hybrid.py', 'test/core/test_hybrid_kernel.py',
                       'test/core/test_clutch_torque_sign.py'], [
        ('clutch torque against the slip (Python modes)', 'drivetrain_sim/core/hybrid.py',
         'state * abs(c.kinetic(w_row @ v_f)))', '-state * abs(c.kinetic(w_row @ v_f)))'),
        ('clutch torque against the slip (compiled modes)',
         'drivetrain_sim/core/hybrid_compiled.py',
         'torques.append(state * c.engagement * c.capacity)',
         'torques.append(-state * c.engagement * c.capacity)'),
        ('kinetic torque of the other sign', 'drivetrain_sim/core/elements/clutch.py',
         'return math.copysign(self.engagement * self.capacity * mu, slip_speed)',
         'return -math.copysign(self.engagement * self.capacity * mu, slip_speed)'),
    ]),
}

SMOKE_MODULE = 'drivetrain_sim/core/loads.py'
#: The smoke run's tests: the hand-made load and engine laws alone (seconds).
SMOKE_TESTS = ['test/core/test_outputs.py::'
               'test_road_load_by_hand_forwards_backwards_and_at_standstill',
               'test/core/test_outputs.py::'
               'test_the_load_torque_of_a_car_rolling_backwards_is_the_road_load_law',
               'test/core/test_outputs.py::test_engine_torque_is_the_throttle_times_the_table']


def scratch_copy():
    """Copy the checkout's tracked files and its built kernel into a fresh folder."""
    root = Path(tempfile.mkdtemp(prefix='drivetrain-mutate-'))
    files = subprocess.run(['git', 'ls-files', '-z'], cwd=REPO, capture_output=True,
                           check=True).stdout.decode().split('\0')
    for name in filter(None, files):
        source = REPO / name
        if source.is_file():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, root / name)
    suffix = sysconfig.get_config_var('EXT_SUFFIX')
    built = REPO / 'drivetrain_sim' / 'core' / f'_kernel{suffix}'
    if built.exists():
        shutil.copy2(built, root / 'drivetrain_sim' / 'core' / built.name)
    return root


def environment():
    """The tests' environment: the scratch copy on the path first, no stray PYTHONPATH."""
    env = dict(os.environ)
    env.pop('PYTHONPATH', None)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return env


def cosmic_ray(*args, cwd):
    """Run a cosmic-ray command of the venv (its console script next to this Python)."""
    tool = Path(sys.executable).with_name('cosmic-ray')
    return subprocess.run([str(tool), *args], cwd=cwd, capture_output=True, text=True,
                          env=environment())


def keep_sample(session, count, seed):
    """
    Mark all but `count` seeded-random mutants of a session as skipped.

    Drawn from the mutants in the order of their operator and occurrence (the job
    ids are random), so a seed draws the same mutants of an unchanged module.
    """
    from cosmic_ray.work_db import use_db, WorkDB
    from cosmic_ray.work_item import WorkerOutcome, WorkResult
    with use_db(str(session), WorkDB.Mode.open) as db:
        items = sorted(db.pending_work_items, key=lambda item: [
            (m.operator_name, m.occurrence) for m in item.mutations])
        ids = [item.job_id for item in items]
        random.Random(seed).shuffle(ids)
        skipped = ids[count:]
        if skipped:
            db.set_multiple_results(skipped, WorkResult(worker_outcome=WorkerOutcome.SKIPPED))


def outcomes(session):
    """(killed, survived, incompetent, survivors' diffs) of a finished session."""
    from cosmic_ray.work_db import use_db, WorkDB
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome
    killed = survived = incompetent = 0
    diffs = []
    with use_db(str(session), WorkDB.Mode.open) as db:
        for item, result in db.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            if result.worker_outcome != WorkerOutcome.NORMAL \
                    or result.test_outcome == TestOutcome.INCOMPETENT:
                incompetent += 1
            elif result.test_outcome == TestOutcome.SURVIVED:
                survived += 1
                diffs.append(result.diff or str(item))
            else:
                killed += 1
    return killed, survived, incompetent, diffs


def mutate_module(root, module, tests, sample, seed, timeout):
    """Run one module's mutants in the scratch copy; return its result dict."""
    tests = [t for t in tests if (root / t.split('::')[0]).exists()]
    command = ' '.join(shlex.quote(word) for word in PYTEST + tests)
    stem = module.replace('/', '_').removesuffix('.py')
    config = root / f'{stem}.toml'
    config.write_text(
        '[cosmic-ray]\n'
        f'module-path = {json.dumps(module)}\n'
        f'timeout = {timeout}\n'
        'excluded-modules = []\n'
        f'test-command = {json.dumps(command)}\n'
        '[cosmic-ray.distributor]\nname = "local"\n')
    session = root / f'{stem}.sqlite'
    done = cosmic_ray('init', str(config), str(session), cwd=root)
    if done.returncode:
        raise SystemExit(f'cosmic-ray init failed for {module}: {done.stderr.strip()}')
    if sample:
        keep_sample(session, sample, seed)
    start = time.monotonic()
    done = cosmic_ray('exec', str(config), str(session), cwd=root)
    if done.returncode:
        raise SystemExit(f'cosmic-ray exec failed for {module}: {done.stderr.strip()[-2000:]}')
    killed, survived, incompetent, diffs = outcomes(session)
    return dict(module=module, tests=tests, killed=killed, survived=survived,
                incompetent=incompetent, seconds=round(time.monotonic() - start, 1),
                survivors=diffs)


def build_kernel(root):
    """Compile the scratch copy's _kernel.c in place; return (ok, compiler output)."""
    done = subprocess.run([sys.executable, 'setup.py', '-q', 'build_ext', '--inplace', '--force'],
                          cwd=root, capture_output=True, text=True, env=environment())
    return done.returncode == 0, done.stdout + done.stderr


def mutate_kernel(root, mutants, tests, timeout):
    """Build and test each hand-listed mutant of _kernel.c in turn; return the result dict."""
    return mutate_by_hand(root, KERNEL, [(name, KERNEL, old, new) for name, old, new in mutants],
                          tests, timeout)


def mutate_by_hand(root, label, mutants, tests, timeout):
    """
    Test each (name, file, text, replacement) mutant in turn; return the result dict.

    A mutant of a .c file is compiled first (one that does not build is
    incompetent); the file is put back after each, and the kernel rebuilt.
    """
    killed, survivors, incompetent = 0, [], 0
    start = time.monotonic()
    built = False
    for name, file, old, new in mutants:
        path = root / file
        original = path.read_text()
        if original.count(old) != 1:
            raise SystemExit(f'mutant {name!r}: its text is not once in {file}')
        try:
            path.write_text(original.replace(old, new))
            if file.endswith('.c'):
                built = True
                ok, log = build_kernel(root)
                if not ok:
                    incompetent += 1
                    continue
            try:
                done = subprocess.run(PYTEST + tests, cwd=root, capture_output=True,
                                      env=environment(), timeout=timeout)
                caught = done.returncode != 0
            except subprocess.TimeoutExpired:
                caught = True
            if caught:
                killed += 1
            else:
                survivors.append(name)
        finally:
            path.write_text(original)
    if built:
        build_kernel(root)
    return dict(module=label, tests=tests, killed=killed, survived=len(survivors),
                incompetent=incompetent, seconds=round(time.monotonic() - start, 1),
                survivors=survivors)


def rate(result):
    """Killed share of the mutants that ran (incompetent ones, which do not build, aside)."""
    ran = result['killed'] + result['survived']
    return result['killed'] / ran if ran else float('nan')


def main(argv=None):
    """Run the mutants; print the kill rates; exit 0 (the rate is a report, not a gate)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--modules', nargs='+', choices=list(MODULES), default=list(MODULES),
                        metavar='MODULE', help='modules to mutate (default: all of MODULES)')
    parser.add_argument('--sample', type=int, default=0,
                        help='mutants a module, drawn by --seed (default 0: all)')
    parser.add_argument('--seed', type=int, default=1, help='seed of --sample (default 1)')
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='seconds a mutant\'s tests may take before it counts as killed')
    parser.add_argument('--no-kernel', action='store_true', help='skip the C kernel mutants')
    parser.add_argument('--kernel-only', action='store_true', help='only the C kernel mutants')
    parser.add_argument('--hand', nargs='+', choices=list(HAND_MUTANTS), metavar='GROUP',
                        help='only these groups of HAND_MUTANTS (minutes): '
                             + ', '.join(HAND_MUTANTS))
    parser.add_argument('--smoke', action='store_true',
                        help='seconds: two mutants of loads.py and one of the kernel')
    parser.add_argument('--json', help='also write the results to this file')
    args = parser.parse_args(argv)
    root = scratch_copy()
    results = []
    try:
        if args.hand:
            for group in args.hand:
                tests, mutants = HAND_MUTANTS[group]
                results.append(mutate_by_hand(root, group, mutants, tests, args.timeout))
                print_result(results[-1])
        elif args.smoke:
            results.append(mutate_module(root, SMOKE_MODULE, SMOKE_TESTS, 2, args.seed,
                                         args.timeout))
            results.append(mutate_kernel(root, KERNEL_MUTANTS[:1], SMOKE_TESTS, args.timeout))
        else:
            if not args.kernel_only:
                for module in args.modules:
                    results.append(mutate_module(root, module, MODULES[module], args.sample,
                                                 args.seed, args.timeout))
                    print_result(results[-1])
            if not args.no_kernel:
                results.append(mutate_kernel(root, KERNEL_MUTANTS, KERNEL_TESTS, args.timeout))
                print_result(results[-1])
                for group, (tests, mutants) in HAND_MUTANTS.items():
                    results.append(mutate_by_hand(root, group, mutants, tests, args.timeout))
                    print_result(results[-1])
    finally:
        shutil.rmtree(root, ignore_errors=True)
    if args.smoke:
        for result in results:
            print_result(result)
    killed = sum(r['killed'] for r in results)
    ran = killed + sum(r['survived'] for r in results)
    print(f'total: {killed}/{ran} killed ({100.0 * killed / max(ran, 1):.1f} %)')
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + '\n')
    return 0


def print_result(result):
    """One line of kill rate, then each survivor."""
    print(f"{result['module']}: {result['killed']}/{result['killed'] + result['survived']} "
          f"killed ({100.0 * rate(result):.1f} %), {result['incompetent']} incompetent, "
          f"{result['seconds']} s", flush=True)
    for survivor in result['survivors']:
        print('  survived:', survivor.strip().replace('\n', '\n    '), flush=True)


if __name__ == '__main__':
    sys.exit(main())
