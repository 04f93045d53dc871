"""`drivetrain-sim info FILE.mcap`: a recording's parameters, duration, counts and peaks."""

import dataclasses


def add_arguments(parser):
    """Add info's arguments to its subparser."""
    parser.add_argument('file', help='a recording (.mcap) of drivetrain_node or simulate')
    parser.add_argument('--namespace', help="the run's namespace (default: the only one)")
    parser.add_argument('--all', action='store_true',
                        help='list every parameter, not only those that differ from the '
                             'defaults')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def text(info, every=False):
    """Format a RunInfo for a terminal."""
    lines = [f'{info.path}',
             f'  run: namespace {info.namespace}, {info.mode} mode, {info.duration:.6g} s, '
             f'{info.samples} samples']
    lines.append('  topics: ' + ', '.join(f'{t} {n}' for t, n in sorted(info.topics.items())))
    shown = info.parameters if every else {k: v for k, (v, _) in info.non_default.items()}
    title = 'parameters' if every else 'parameters that differ from the defaults'
    title = ('node ' if info.elements else '') + title
    lines.append(f'  {title} ({len(shown)} of {len(info.parameters)}):')
    for name in sorted(shown):
        default = info.non_default.get(name, (None, None))[1]
        value = shown[name]
        if name == 'model.description' and value:
            value = f'<the description, {len(value.splitlines())} lines of YAML>'
            default = None
        lines.append(f'    {name} = {value!r}'.replace("'<", '<').replace(">'", '>')
                     + (f'  (default {default!r})' if default is not None else ''))
    if info.input_sources:
        oldest = '' if info.oldest_input is None else \
            f'; the oldest input in effect {info.oldest_input:.6g} s old'
        lines.append('  inputs in effect (drivetrain/state): ' + ', '.join(
            f'{name} {n} cycles' for name, n in info.input_sources.items()) + oldest)
    if info.elements:
        lines += _element_lines(info, every)
    if info.changes:
        lines.append(f'  parameter changes ({len(info.changes)}):')
        for t, change in info.changes:
            items = ', '.join(f'{k}={v!r}' for k, v in change.items())
            lines.append(f'    t = {t:.6f} s: {items}')
    if info.parameters.get('model.description'):
        lines.append('  a described drivetrain: drivetrain/joint_states carries every inertia '
                     'and drivetrain/spring_torques every spring, by name; the three-mass '
                     'peaks do not apply (simulate --json gives its spring peaks)')
        return '\n'.join(lines)
    lines.append('  peaks:                          lowest        at s        highest      at s')
    for p in info.peaks:
        label = f'{p.quantity}' + (f', {p.unit}' if p.unit else '')
        lines.append(f'    {label:28s} {p.low:12.6g} {p.low_time:9.4f} {p.high:14.6g} '
                     f'{p.high_time:9.4f}')
    return '\n'.join(lines)


def _element_lines(info, every):
    """Return the lines of a described drivetrain's element parameters, and which is which."""
    shown = info.elements if every else {k: v for k, (v, _) in
                                         info.element_non_default.items()}
    if every:
        lines = [f'  element parameters of the description ({len(shown)}):']
    elif shown:
        lines = ["  element parameters that differ from the description's values "
                 f'({len(shown)} of {len(info.elements)}):']
    else:
        lines = [f'  element parameters: all {len(info.elements)} at the description\'s '
                 'values (--all lists them)']
    for name in sorted(shown):
        default = info.element_non_default.get(name, (None, None))[1]
        lines.append(f'    {name} = {shown[name]!r}'
                     + (f"  (the description's {default!r})" if default is not None else ''))
    if info.shadowed:
        elements = ', '.join(sorted({name.split('.')[0] for name in info.shadowed}))
        lines.append(f"  which is which: {', '.join(info.shadowed)} here are element "
                     f"parameters (the description's {elements}), not the paper car's "
                     'parameters of the same names (its three masses), which a described '
                     'drivetrain does not use')
    return lines


def main(args):
    """Run `drivetrain-sim info`; return the exit code."""
    from ._json import dumps
    from ..files.recording import read_run, topic_counts
    from ..ros.recorder import read_parameters
    from ..files.run_info import run_info
    run = read_run(args.file, args.namespace)
    initial, changes = read_parameters(args.file)
    info = run_info(run, initial, changes, topics=topic_counts(args.file))
    if info.parameters.get('model.description'):
        # Its joint_states are not the three masses: their peaks would mislead.
        info = dataclasses.replace(info, peaks=())
    print(dumps(dataclasses.asdict(info)) if args.json else text(info, every=args.all))
    return 0
