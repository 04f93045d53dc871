"""The options analyze and tune share, and their checks."""

from . import _checks


def add_sizing_options(parser):
    """Add the options analyze and tune share to a subparser."""
    parser.add_argument('--config', metavar='FILE',
                        help='ROS 2 parameter YAML file, or a recording (.mcap): the '
                             'parameters its node started with (default: the built-in car)')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                        help='override a parameter of the file (repeatable)')
    parser.add_argument('--order', type=float, metavar='K',
                        help="engine order of the excitation, ωe = K·engine speed (default: "
                             "the file's excitation.order if > 0, else 2)")
    parser.add_argument('--damping-ratio', type=float, default=0.02, metavar='Z',
                        help='damping ratio put on a link the file leaves undamped, for the '
                             'damped curves (default 0.02)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def check_sizing_options(args):
    """Refuse a shared option's value that is not allowed (UserError, one line)."""
    _checks.positive('--order', args.order, 'engine order', '2')
    _checks.positive('--damping-ratio', args.damping_ratio, 'of critical damping', '0.02')
