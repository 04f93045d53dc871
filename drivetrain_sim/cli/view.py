"""`drivetrain-sim view`: a recording in rerun with the live blueprint, or saved as .rrd."""

from . import _output


def add_arguments(parser):
    """Add view's arguments to its subparser."""
    parser.add_argument('file', help='a recording (.mcap) with our topics, any namespace')
    parser.add_argument('--save', metavar='OUT.rrd', help='write this .rrd and open no viewer')
    parser.add_argument('--namespace', help='which run, if the file holds several')
    _output.add_force(parser, 'the .rrd (--save, or REC.rrd beside the recording where no '
                              'viewer opens)')


def main(args):
    """Run `drivetrain-sim view`; return the exit code."""
    from ..viz.view import view
    _output.refuse_existing([args.save], args.force)
    result = view(args.file, save=args.save, namespace=args.namespace,
                  overwrite=args.force)
    print(result.message)
    return 0
