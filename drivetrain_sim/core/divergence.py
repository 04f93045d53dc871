"""
Where a re-simulation parts from its recording, and the likeliest why.

`drivetrain-sim simulate REC` replays the node's rule exactly, so with the
recording's own parameters the outputs agree bit for bit until something the
offline run cannot know: the node measured input_timeout on the wall clock
(the re-run on the recorded stamps), or took an input at another tick than its
stamp says. divergence() finds the first tick where any joint output differs
at all and looks around it for the cause. No ROS imports.
"""

import numpy as np

from .offline import Inputs, PARAMETERS

#: The 9 columns of the joint rows (positions, speeds, efforts of the three joints).
JOINT_COLUMNS = ('engine_angle', 'vehicle_angle', 'absorber_angle', 'engine_speed',
                 'vehicle_speed', 'absorber_speed', 'engine_torque', 'shaft_torque',
                 'absorber_torque')


def first_difference(simulated, recorded):
    """Return (row, column) of the first output that differs at all, or None."""
    n = min(len(simulated), len(recorded))
    differs = simulated[:n] != recorded[:n]
    rows = np.flatnonzero(differs.any(axis=1))
    if not len(rows):
        return None
    row = int(rows[0])
    return row, int(np.flatnonzero(differs[row])[0])


def divergence(times, simulated, recorded, events, values, overridden=()):
    """
    Return where the runs part: {'identical': bool, 'time': s, 'output': name, 'reason'}.

    times: the simulated ticks, s; simulated, recorded: joint rows (n, 9);
    events: the offline events (Inputs blocks and parameter Events); values:
    the run's parameters (input_timeout); overridden: the names --set changed.
    """
    times = np.asarray(times, dtype=float)
    found = first_difference(np.asarray(simulated), np.asarray(recorded))
    if found is None:
        compared = min(len(simulated), len(recorded))
        return {'identical': True, 'time': None, 'output': None, 'compared': compared,
                'reason': f'identical over all {compared} ticks'}
    row, column = found
    t = float(times[row])
    period = float(times[1] - times[0]) if len(times) > 1 else 0.0
    result = {'identical': False, 'time': t, 'output': JOINT_COLUMNS[column],
              'compared': min(len(simulated), len(recorded))}
    result['reason'] = _reason(t, row, period, events, values, overridden)
    return result


def _reason(t, row, period, events, values, overridden):
    if overridden and row == 0:
        return f"--set {', '.join(sorted(overridden))} changes the model from the first tick"
    since = t - period
    for event in events:
        if not isinstance(event, Inputs) and event.kind == PARAMETERS and \
                since - period <= event.time <= t:
            return (f'a parameter change stamped t = {event.time:.6f} s '
                    f"({', '.join(sorted(event.value))}) applied at another tick")
    inputs = np.sort(np.concatenate([np.asarray(e.times, dtype=float) for e in events
                                     if isinstance(e, Inputs)] or [np.empty(0)]))
    timeout = float(values.get('input_timeout', 0.5))
    before = inputs[inputs < t]
    gap = t - float(before[-1]) if len(before) else t
    if gap >= 0.5 * timeout:
        last = f'the last input before it at t = {before[-1]:.6f} s' if len(before) \
            else 'no input before it'
        return (f'an input timeout: {last}, {gap:.3f} s earlier (input_timeout '
                f'{timeout:g} s); the node times inputs out on the wall clock, the '
                're-simulation on the recorded stamps')
    near = inputs[(inputs >= since - period) & (inputs <= t)]
    if len(near):
        return (f'an input applied at another tick: the one stamped t = {near[-1]:.6f} s '
                'reached the node between other ticks than its stamp says')
    return 'not found: no input, timeout or parameter change near it'
