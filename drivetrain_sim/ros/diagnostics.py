"""
The node's /diagnostics statuses, built from plain snapshots of its parts.

One DiagnosticStatus each for timing, control (paused or playing, /clock
jumps and silences), inputs, simulation, recorder and rerun,
named 'NODE: part' with NODE the node's full name less its leading slash
('drivetrain_sim: timing' in the root namespace, 'rig1/drivetrain_sim: timing'
under /rig1) and hardware_id the full name, so a monitor tells two nodes
apart on the global /diagnostics; values are strings, as the message has
them. Levels: timing WARN when over 1 % of the cycles were late or publishes
failed since the last report, inputs
WARN while stale, simulation ERROR for FAULT_HOLD s after a non-finite reset,
recorder ERROR when it failed (WARN when it dropped), rerun WARN on trouble,
plausibility WARN when the engine turned backwards or below its stall speed,
or the vehicle backwards under a constant load, since the last report
(plausibility.py).
"""

from . import messages as M
from ..core.inputs import STALE

#: How long the simulation status stays ERROR after a non-finite reset, s.
FAULT_HOLD = 5.0
#: Share of late cycles between two reports above which timing is WARN (1 %: 10 a second).
LATE_WARN_SHARE = 0.01


def timing_status(mode, rate, published, pacer=None, late_before=0, publish_failures=0,
                  failures_before=0, publish_error='', cycles_before=0):
    """
    Return the timing part; pacer: the realtime loop's timing.Pacer, or None.

    WARN when more than LATE_WARN_SHARE of the cycles since the last report
    (pacer.cycles less cycles_before) were late: a loaded desktop makes a
    few late cycles a second, which is no fault of the run.

    publish_failures: messages a publisher refused so far (WARN when the count
    grew since the last report, failures_before), publish_error the latest reason.
    """
    values = {'mode': mode, 'publish_rate_hz': f'{rate:.1f}', 'published': published,
              'publish_failures': publish_failures, 'last_publish_error': publish_error or '-'}
    level, message = M.OK, 'on time'
    if pacer is not None:
        values.update(late_cycles=pacer.late, resyncs=pacer.resyncs,
                      max_lateness_ms=f'{pacer.max_lateness_ns / 1e6:.3f}')
        stats = pacer.period_percentiles()
        if stats:
            values.update(period_p50_ms=f'{stats[0] * 1e3:.3f}',
                          period_p99_ms=f'{stats[1] * 1e3:.3f}',
                          period_max_ms=f'{stats[2] * 1e3:.3f}')
        late, cycles = pacer.late - late_before, pacer.cycles - cycles_before
        if late > LATE_WARN_SHARE * max(cycles, 1):
            level = M.WARN
            message = f'{late} late cycles of {cycles} since the last report'
        elif late:
            message = f'on time ({late} late cycles of {cycles} since the last report, ' \
                      f'within the {LATE_WARN_SHARE:.0%} allowed)'
    if publish_failures > failures_before:
        lost = f'{publish_failures - failures_before} messages not published since the ' \
               f'last report ({publish_error})'
        message = lost if level == M.OK else f'{message}; {lost}'
        level = M.WARN
    return 'timing', level, message, values


def control_status(paused, mode, clock_jumps, clock_silences, clock_silent, clock_age,
                   duplicates=0):
    """
    Return the control part: playing or paused, and in lockstep /clock's jumps and silences.

    WARN while /clock is silent or none came yet; clock_age: s since the latest /clock,
    or None. ERROR while `duplicates` other nodes of the same full name run.
    """
    values = {'state': 'paused' if paused else 'playing', 'duplicate_names': duplicates}
    if mode == 'external':
        values.update(clock_jumps=clock_jumps, clock_silences=clock_silences,
                      clock_age_s='none' if clock_age is None else f'{clock_age:.3f}')
    message = values['state']
    if clock_jumps:
        message += f'; /clock jumped {clock_jumps} times'
    if duplicates:
        return ('control', M.ERROR, message + f'; {duplicates} other nodes of this name '
                'running', values)
    if clock_silent:
        silence = '; /clock silent' if clock_age is not None else '; waiting for a first /clock'
        return 'control', M.WARN, message + silence, values
    return 'control', M.OK, message, values


def inputs_status(inputs, now, mean_torque):
    """Return the inputs part of an inputs.InputArbiter at time `now`."""
    source, age = inputs.source(now), inputs.age(now)
    values = {'source': source, 'age_s': 'none' if age is None else f'{age:.3f}',
              'received': inputs.received, 'refused': inputs.refused,
              'stale_events': inputs.stale_events,
              'last_refusal': inputs.last_refusal or '-',
              'mean_torque_Nm': f'{mean_torque:.3f}'}
    stale = source == STALE
    return ('inputs', M.WARN if stale else M.OK,
            'stale: zero torque' if stale else f'from {source}', values)


def simulation_status(sim_time, faults, since_fault):
    """Return the simulation part; since_fault: s since the last non-finite reset, or None."""
    faulted = since_fault is not None and since_fault < FAULT_HOLD
    return ('simulation', M.ERROR if faulted else M.OK,
            'state became non-finite: reset' if faulted else 'finite',
            {'time_s': f'{sim_time:.6f}', 'non_finite_resets': faults})


def plausibility_status(verdict):
    """Return the plausibility part of a plausibility.Verdict."""
    w = verdict.window
    values = {'engine_speed_min_rad_s': 'none' if not w.samples else f'{w.engine_speed_min:.3f}',
              'shaft_speed_min_rad_s': 'none' if not w.samples else f'{w.vehicle_speed_min:.3f}',
              'samples': w.samples}
    values.update({f'{name}_swing_max_rad': f'{swing:.3f}' for name, swing, _ in w.swings})
    if verdict.warnings:
        return 'plausibility', M.WARN, '; '.join(verdict.warnings), values
    return 'plausibility', M.OK, 'plausible' if w.samples else 'no outputs', values


def recorder_status(status):
    """Return the recorder part from Recorder.status() (None: recording disabled)."""
    if status is None:
        return 'recorder', M.OK, 'disabled', {}
    if status['state'] == 'error':
        level, message = M.ERROR, f'recording to {status["path"]} failed: {status["error"]}'
    elif status['dropped']:
        level = M.WARN
        message = f'{status["dropped"]} messages dropped (the disk did not keep up)'
    else:
        level, message = M.OK, f'recording to {status["path"]}'
    return ('recorder', level, message,
            {k: status[k] for k in ('state', 'path', 'written', 'flushed', 'dropped', 'queue',
                                    'error')})


def viewer_status(status):
    """Return the rerun part from LiveLogger.status() (None: rerun.mode off)."""
    if status is None:
        return 'rerun', M.OK, 'off', {}
    trouble = status['last_error'] or status['warning']
    level = M.WARN if trouble or status['samples_dropped_buffer_full'] else M.OK
    return ('rerun', level, f'{status["state"]}' + (f': {trouble}' if trouble else ''),
            {k: v for k, v in status.items() if not isinstance(v, dict)})


def named(node_name, part):
    """Return (status name, hardware_id) of a part of the node called node_name."""
    return f'{node_name.lstrip("/")}: {part}', node_name


def array_of(node_name, parts):
    """Return DiagnosticStatus messages of (part, level, message, values) tuples."""
    out = []
    for part, level, message, values in parts:
        name, hardware_id = named(node_name, part)
        out.append(M.status(name, level, message, values, hardware_id))
    return out


def parts_of(statuses, node_name=None):
    """
    Return {part: (level, message, values)} of the statuses named as named() names them.

    The reader of this module's naming, for tools that watch /diagnostics
    (benchmarks/bench_node.py, tools/soak.py): only statuses whose name has
    the 'NODE: part' form (and, with node_name, whose hardware_id is that
    node's full name) are taken; level is an int, values a dict of strings.
    """
    parts = {}
    for status in statuses:
        if node_name is not None and status.hardware_id != node_name:
            continue
        _, sep, part = status.name.rpartition(': ')
        if not sep or (node_name is not None and status.name != named(node_name, part)[0]):
            continue
        level = status.level
        level = int.from_bytes(level, 'little') if isinstance(level, bytes) else int(level)
        parts[part] = (level, status.message, {kv.key: kv.value for kv in status.values})
    return parts
