"""`drivetrain-sim fmu --out NAME.fmu`: the run's drivetrain as a co-simulation FMU (FMI 2, 3)."""

from . import _output


def add_arguments(parser):
    """Add fmu's arguments to its subparser."""
    parser.add_argument('--out', metavar='NAME.fmu', required=True,
                        help='the FMU to write (a zip: modelDescription.xml, the binary for '
                             'this platform, its sources)')
    _output.add_force(parser, '--out')
    parser.add_argument('--config', metavar='FILE',
                        help='node parameter YAML or a recording whose parameters to bake in '
                             '(model.file: a described drivetrain)')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                        help='override a parameter, e.g. absorber.enabled=true (repeatable)')
    parser.add_argument('--fmi', type=int, choices=(2, 3), default=2,
                        help='the standard: 2 (FMI 2.0, the default) or 3 (FMI 3.0)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def text(built):
    """Return the report of a build: what is inside and how to load it."""
    counts = built.as_json()['variables']
    model = built.model
    what = ("the paper's three-mass car" if model.kind == 'paper'
            else f'a described drivetrain of {len(model.names)} inertias')
    if model.pendulum_names:
        what += f' and {len(model.pendulum_names)} pendulum absorber' + (
            's' if len(model.pendulum_names) > 1 else '')
    tunable = sum(v.variability == 'tunable' for v in model.variables)
    return '\n'.join([
        f'{built.path}: FMI {built.version}.0 co-simulation, {what}, {built.size} bytes '
        f'({built.compiler})',
        f"  {counts.get('parameter', 0)} parameters ({tunable} tunable), "
        f"{counts.get('input', 0)} inputs, {counts.get('output', 0)} outputs; "
        f'physics step {model.step:g} s: a communication step must be a whole number of them',
        f"  load it: fmpy.simulate_fmu('{built.path}', stop_time=..., "
        f'output_interval={2 * model.step:g}, input=...)  (docs/fmu.md)'])


def main(args):
    """Run `drivetrain-sim fmu`; 0 when the FMU was written."""
    from ._json import dumps
    from ..files.config import read_config
    from ..files.fmu import build
    _output.refuse_existing([args.out], args.force)
    config = read_config(args.config, args.set)
    built = build(args.out, config.values, config.description, version=args.fmi)
    if args.json:
        result = dict(built.as_json(), command='fmu', config=args.config)
        print(dumps(result))
    else:
        print(text(built))
    return 0
