"""
Benchmark: the FMU of `drivetrain-sim fmu` under fmpy's master against our own simulate.

Usage: .venv/bin/python benchmarks/bench_fmu.py [--duration S] [--repeat R] [--smoke]
[--results DIR]

The FMU of the run-up's parameters (the built-in car with its absorber) is
built here, then in the same run:

- our simulate: the run-up through `drivetrain-sim simulate`'s computation
  (its Runtime and offline.drive, the compiled kernel; no MCAP writing);
- fmpy.simulate_fmu of the FMU with the same input, one 1-ms communication
  step a tick (fmpy's master in Python, the FMU's calls through ctypes);
- one doStep of 1 ms: through fmpy's FMU2Slave (ctypes), and from a small C
  master compiled here that loads the FMU's binary with dlopen (no Python:
  what a real-time rig pays).

Before it measures, it checks that the FMU's shaft torque equals simulate's
bit for bit. Then the pendulum car (config/drivetrain_rwd_pendulum.yaml): its
FMU's swing through the tip-in checked equal to simulate's bit for bit
(docs/fmu.md), and one doStep of 1 ms of it from C (a
figure, no goal). Goals: the FMU under fmpy at least real time (a simulated second
per wall second at a 1-ms step), and one doStep of 1 ms from C under 50 µs
(a twentieth of a 1-kHz rig's period).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import _results  # noqa: E402 (benchmarks/, the script's own folder)
from drivetrain_sim.core.offline import drive, Sink  # noqa: E402
from drivetrain_sim.files import fmu as F  # noqa: E402
from drivetrain_sim.files.config import read_config  # noqa: E402
from drivetrain_sim.ros.simulate import from_scenario  # noqa: E402

CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'config')
RUNUP = os.path.join(CONFIG, 'scenario_runup_paper.yaml')
TIPIN = os.path.join(CONFIG, 'scenario_tipin.yaml')
PENDULUM_CAR = os.path.join(CONFIG, 'drivetrain_rwd_pendulum.yaml')
#: The pendulum car's FMU against simulate, of the swing's peak: the same floats.
PENDULUM_AGREEMENT = 0.0
GOAL_REAL_TIME = 1.0       # simulated s per wall s of the FMU under fmpy
GOAL_DO_STEP_US = 50.0     # one doStep of 1 ms, called from C

#: A C master: instantiate, initialize, then time `steps` doSteps of 1 ms at a throttle.
C_MASTER = r'''
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"
static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) { (void)e; (void)n; (void)s; (void)c; puts(m); }
int main(int argc, char **argv)
{
    void *so = dlopen(argv[1], RTLD_NOW);
    if (!so) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    long steps = atol(argv[3]);
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)dlsym(so, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(so, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)dlsym(so, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave =
        (fmi2ExitInitializationModeTYPE *)dlsym(so, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)dlsym(so, "fmi2DoStep");
    fmi2SetRealTYPE *set = (fmi2SetRealTYPE *)dlsym(so, "fmi2SetReal");
    fmi2GetRealTYPE *get = (fmi2GetRealTYPE *)dlsym(so, "fmi2GetReal");
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = inst("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return 1;
    setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    enter(c);
    leave(c);
    fmi2ValueReference throttle = (fmi2ValueReference)atoi(argv[4]);
    fmi2ValueReference shaft = (fmi2ValueReference)atoi(argv[5]);
    double pedal = 0.5, out = 0.0, sum = 0.0;
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long k = 0; k < steps; k++) {
        set(c, &throttle, 1, &pedal);
        if (step(c, k * 1e-3, 1e-3, fmi2True) != fmi2OK) return 2;
        get(c, &shaft, 1, &out);
        sum += out;
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.9f %.17g\n", (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec), sum);
    return 0;
}
'''


class _Collect(Sink):
    def __init__(self):
        self.shaft = []

    def on_inputs(self, topic, times, values, accepted, reasons):
        pass

    def on_outputs(self, times, outputs):
        self.shaft.append(np.asarray(outputs.shaft_torque))


def ours(duration):
    """Run simulate's computation of the run-up; return (shaft torque, wall s, runtime, input)."""
    runtime, ticks, events, _, _ = from_scenario(RUNUP, [f'timing.duration={duration}'])
    sink = _Collect()
    start = time.perf_counter()
    drive(runtime, ticks, events, sink)
    wall = time.perf_counter() - start
    return np.concatenate(sink.shaft), wall, runtime, events[0]


def under_fmpy(path, runtime, events, duration):
    """Run fmpy.simulate_fmu over the same input; return (shaft torque, wall s)."""
    from fmpy import simulate_fmu
    # The other two inputs held at their start values (fmpy warns of an input left out).
    table = np.array([(t, v, 0.0, False) for t, v in zip(events.times, events.values)],
                     dtype=[('time', float), ('engine.throttle', float),
                            ('engine.torque', float), ('engine.use_torque', bool)])
    start = time.perf_counter()
    result = simulate_fmu(path, start_time=0.0, stop_time=duration,
                          output_interval=runtime.period, input=table, output=['shaft.torque'])
    return result['shaft.torque'][1:], time.perf_counter() - start


def do_step_ctypes(path, folder, steps):
    """Return the mean wall µs of one 1-ms doStep through fmpy's FMU2Slave (ctypes)."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=F.MODEL_NAME)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr['engine.throttle']], [0.5])
    start = time.perf_counter()
    for k in range(steps):
        fmu.doStep(k * 1e-3, 1e-3)
    wall = time.perf_counter() - start
    fmu.terminate()
    fmu.freeInstance()
    return 1e6 * wall / steps


def do_step_c(path, folder, work, steps, output='shaft.torque'):
    """Return the mean wall µs of set input, doStep of 1 ms, get `output` from a C master."""
    from fmpy import read_model_description
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    source = os.path.join(work, 'master.c')
    binary = os.path.join(work, 'master')
    with open(source, 'w', encoding='ascii') as stream:
        stream.write(C_MASTER)
    subprocess.run(F.compiler() + ['-O2', '-I', F.fmi_headers(), source, '-o', binary, '-ldl'],
                   check=True)
    library = os.path.join(folder, 'binaries', F.platform(), F.MODEL_NAME + '.so')
    done = subprocess.run([binary, library, md.guid, str(steps), str(vr['engine.throttle']),
                           str(vr[output])], capture_output=True, text=True, check=True)
    seconds = float(done.stdout.split()[0])
    return 1e6 * seconds / steps


def pendulum_check(work, duration):
    """Build the pendulum car's FMU; return (it, its swing's worst difference of the peak, ticks)."""
    from fmpy import simulate_fmu
    from drivetrain_sim.files.scenario import load
    from drivetrain_sim.ros.simulate_chain import drive as chain_drive
    assignments = [f'model.file={PENDULUM_CAR}']
    config = read_config(None, assignments)
    built = F.build(os.path.join(work, 'pendulum.fmu'), config.values, config.description)
    _, _, outputs, inputs, _ = chain_drive(load(TIPIN),
                                           assignments + [f'timing.duration={duration}'])
    table = np.array([(1e-3 * k, v, 0.0, False) for k, v in enumerate(inputs)],
                     dtype=[('time', float), ('engine.throttle', float),
                            ('engine.torque', float), ('engine.use_torque', bool)])
    result = simulate_fmu(built.path, start_time=0.0, stop_time=1e-3 * len(inputs),
                          output_interval=1e-3, input=table, output=['pendulum.swing'])
    swing = outputs.swing('pendulum')
    worst = float(np.max(np.abs(result['pendulum.swing'][1:] - swing)) / np.abs(swing).max())
    return built, worst, len(inputs)


def main(argv=None):
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=20.0,
                        help='simulated seconds of the run-up (its own 20 s by default)')
    parser.add_argument('--repeat', type=int, default=3, help='best of this many runs')
    parser.add_argument('--steps', type=int, default=100_000,
                        help='doSteps timed from C (and a tenth of them through ctypes)')
    _results.add_arguments(parser)
    args = parser.parse_args(argv)
    full = (args.duration, args.repeat, args.steps) == (20.0, 3, 100_000)
    if args.smoke:
        args.duration, args.repeat, args.steps = 1.0, 1, 2000
    results = _results.Results('bench_fmu', _results.mode(args, full))
    with tempfile.TemporaryDirectory(prefix='bench-fmu-') as work:
        config = read_config(None, ['absorber.enabled=true'])
        start = time.perf_counter()
        built = F.build(os.path.join(work, 'runup.fmu'), config.values, config.description)
        build_s = time.perf_counter() - start
        import fmpy
        folder = fmpy.extract(built.path, unzipdir=os.path.join(work, 'x'))
        reference, _, runtime, events = ours(args.duration)
        fmu_shaft, _ = under_fmpy(built.path, runtime, events, args.duration)
        if not np.array_equal(fmu_shaft, reference):
            worst = float(np.max(np.abs(fmu_shaft - reference)))
            sys.exit(f'the FMU departs from simulate by {worst:g} N·m: nothing measured')
        print(f'cross-check: the FMU\'s shaft torque equals simulate\'s bit for bit over '
              f'{len(reference)} ticks')
        our_walls = [ours(args.duration)[1] for _ in range(args.repeat)]
        fmu_walls = [under_fmpy(built.path, runtime, events, args.duration)[1]
                     for _ in range(args.repeat)]
        ctypes_us = min(do_step_ctypes(built.path, folder, max(1, args.steps // 10))
                        for _ in range(args.repeat))
        c_us = min(do_step_c(built.path, folder, work, args.steps) for _ in range(args.repeat))
        pendulum, swing_worst, swing_ticks = pendulum_check(work, min(args.duration, 10.0))
        if not swing_worst <= PENDULUM_AGREEMENT:
            sys.exit(f"the pendulum car's FMU departs from simulate by {swing_worst:g} of the "
                     f'peak swing (it should be bit for bit): nothing more measured')
        pendulum_folder = fmpy.extract(pendulum.path, unzipdir=os.path.join(work, 'p'))
        pendulum_us = min(do_step_c(pendulum.path, pendulum_folder, work, args.steps,
                                    'pendulum.swing') for _ in range(args.repeat))
    ours_rate = args.duration / min(our_walls)
    fmu_rate = args.duration / min(fmu_walls)
    print(f'FMU built in {build_s:.2f} s ({built.size} bytes, {built.compiler})')
    print(f"{'':44s}{'sim s / wall s':>16s}{'wall s':>10s}")
    print(f"{'our simulate (Runtime, offline.drive)':44s}{ours_rate:16.1f}"
          f'{min(our_walls):10.3f}')
    print(f"{'the FMU under fmpy.simulate_fmu, 1-ms steps':44s}{fmu_rate:16.1f}"
          f'{min(fmu_walls):10.3f}')
    print(f'  ratio: our simulate is {ours_rate / fmu_rate:.1f}x the FMU under fmpy '
          f'(median of {args.repeat}: {statistics.median(fmu_walls):.3f} s)')
    print(f'one doStep of 1 ms (2 physics steps): {c_us:.2f} µs from C (set input, doStep, '
          f'get output), {ctypes_us:.1f} µs through fmpy\'s ctypes')
    results.figure('our simulate, run-up', f'{ours_rate:.0f} sim s / wall s')
    results.figure('FMU under fmpy.simulate_fmu', f'{fmu_rate:.1f} sim s / wall s')
    print(f"the pendulum car's FMU: its swing within {swing_worst:.2g} of simulate's peak over "
          f'{swing_ticks} ticks of the tip-in; one doStep of 1 ms {pendulum_us:.2f} µs from C')
    results.figure('doStep 1 ms through ctypes', f'{ctypes_us:.1f} µs')
    results.figure('pendulum car: doStep 1 ms from C', f'{pendulum_us:.2f} µs')
    print('Goals')
    for what, ok, measured, target in (
            ('FMU under fmpy, 1-ms steps', fmu_rate >= GOAL_REAL_TIME,
             f'{fmu_rate:.1f} sim s / wall s', f'>= {GOAL_REAL_TIME:g}'),
            ('one doStep of 1 ms from C', c_us <= GOAL_DO_STEP_US, f'{c_us:.2f} µs',
             f'<= {GOAL_DO_STEP_US:g} µs')):
        print(f'  {what}: {measured} ({target}) -> ' + results.goal(what, ok, measured, target))
    _results.save(results, args)
    return 0


if __name__ == '__main__':
    sys.exit(main())
