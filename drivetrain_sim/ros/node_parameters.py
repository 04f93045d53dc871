"""
The node's parameters: their descriptors, their types, and the checks of a change.

Every parameter is declared from its core.parameters.ParameterSpec
(`descriptor`: meaning, unit, range, read-only); a start value or a change
of the wrong kind is refused in one line of the spec's own words
(`as_declared`, ParametersMixin._checked), a misspelt name with did-you-mean,
and the whole model is checked by the Runtime before a change applies.
"""

import array

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, \
    SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core import parameters as P
from ..core.errors import unknown_name
from ..core.model import ParameterError


def descriptor(spec):
    """Return the ParameterDescriptor of a ParameterSpec: meaning, unit, range, read-only."""
    d = ParameterDescriptor(description=spec.full_description, read_only=not spec.live)
    if spec.low is not None and isinstance(spec.default, float):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif spec.low is not None and spec.kind == 'whole number':
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    if spec.name in P.CHOICES:
        d.additional_constraints = 'one of: ' + ', '.join(P.CHOICES[spec.name])
    if spec.name == 'realtime.cpu_affinity':
        d.dynamic_typing = True     # `-p realtime.cpu_affinity:=1` arrives as an integer
    if not spec.live:
        d.additional_constraints = (d.additional_constraints + '; ' if
                                    d.additional_constraints else '') + \
            'read-only: set it at start (--ros-args -p NAME:=VALUE or a params file)'
    return d


def _plain(value):
    return list(value) if isinstance(value, (array.array, tuple)) else value


#: Parameters whose type follows the value given (descriptor's dynamic_typing).
DYNAMIC = ('realtime.cpu_affinity',)


def as_declared(name, parameter, specs=None):
    """
    Return `parameter` with the type its spec declares, or raise ParameterError (one line).

    A number is a number (docs/usage.md): 1 for a double is 1.0, 5.0 for a
    whole number is 5; anything else of another type (2.5 for a whole number,
    a string for a number) is refused in the spec's own words, not rclpy's
    "expected '3' got '4'". Parameters without a spec are returned as they are.
    """
    spec = (P.SPECS if specs is None else specs).get(name)
    if spec is None or name in DYNAMIC:
        return parameter
    declared = Parameter.Type.from_parameter_value(spec.default)
    if parameter.type_ == declared:
        return parameter
    value = spec.check(None if parameter.type_ == Parameter.Type.NOT_SET
                       else _plain(parameter.value))
    return Parameter(name, declared, value)


class ParametersMixin:
    """DrivetrainNode's parameter handling: start values, timing mode, runtime changes."""

    def declare_specs(self):
        """Declare every parameter of self.specs; return name -> its start value (plain)."""
        self._widen_integer_overrides()
        for spec in self.specs.values():
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
        self._refuse_unknown_overrides()
        return self.parameter_values()

    def parameter_values(self):
        """Return name -> the present value (plain Python) of every parameter of self.specs."""
        values = {name: _plain(self.get_parameter(name).value) for name in self.specs}
        if isinstance(values['realtime.cpu_affinity'], int):
            values['realtime.cpu_affinity'] = str(values['realtime.cpu_affinity'])
        return values

    def _widen_integer_overrides(self):
        """
        Give each start value its declared type: `-p absorber.inertia:=1` is 1.0.

        rcl types `1` as INTEGER and rclpy would refuse it for a DOUBLE
        parameter (and 5.0 for an INTEGER one); a number is a number
        (docs/usage.md), so the start value is made the type it means before
        it is declared, and one of the wrong kind is refused in our words.
        """
        for name, override in list(self._parameter_overrides.items()):
            self._parameter_overrides[name] = as_declared(name, override, self.specs)

    def _mode(self, mode):
        """
        Return the timing mode, with use_sim_time never in silent conflict with it.

        use_sim_time:=true means following /clock: it implies external mode
        when timing.mode is not given, and is refused beside a timing.mode
        of realtime or fast (which own their time).
        """
        if not self.get_parameter('use_sim_time').value:
            return mode
        if mode != 'external' and 'timing.mode' in self._parameter_overrides:
            raise ParameterError(
                f"use_sim_time:=true with timing.mode = '{mode}' is not allowed: use_sim_time "
                "follows /clock, which is timing.mode 'external' (lockstep); drop one of them")
        if mode != 'external':
            self.get_logger().info("use_sim_time:=true: timing.mode 'external' (lockstep with "
                                   '/clock)')
        return 'external'

    def _refuse_unknown_overrides(self):
        """
        Refuse a start parameter (-p, --params-file) that names no declared parameter.

        rclpy keeps every override rcl matched to this node (its name and
        namespace, '/**' too) in Node._parameter_overrides and uses only those
        that get declared: a misspelt name would be ignored without a word.
        qos_overrides.* are declared by publishers that opt in (none here).
        """
        declared = set(self._parameters)
        unknown = sorted(n for n in self._parameter_overrides
                         if n not in declared and not n.startswith('qos_overrides.'))
        if unknown:
            raise ParameterError('; '.join(unknown_name(n, self.specs) for n in unknown))

    def set_parameters(self, parameter_list):
        """Set each parameter on its own (set_parameters_atomically): a result each, no raise."""
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def set_parameters_atomically(self, parameter_list):
        """
        Set parameters at runtime, refusing in one line what rclpy would refuse in its own.

        An unknown name (with did-you-mean), a value of the wrong type or out
        of range, a read-only parameter and use_sim_time are refused here,
        before rclpy's checks and callbacks (its TimeSource would switch the
        clock on use_sim_time before any callback could refuse it); the rest
        goes on to rclpy and _on_set_parameters, which checks the whole model.
        """
        checked = []
        try:
            for parameter in parameter_list:
                checked.append(self._checked(parameter))
        except ParameterError as error:
            self.get_logger().warning(f'refused parameters: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return Node.set_parameters_atomically(self, checked)

    def _checked(self, parameter):
        """Return a runtime parameter in its declared type; raise ParameterError if refused."""
        name = parameter.name
        if not self.has_parameter(name):
            raise ParameterError(unknown_name(name, self.specs))
        if name == 'use_sim_time':
            if parameter.value != self.get_parameter(name).value:
                raise ParameterError(
                    f'use_sim_time = {parameter.value!r} cannot change while the node runs '
                    f'(it runs in {self.mode} mode): set it at start (--ros-args -p '
                    'use_sim_time:=true for lockstep with /clock)')
            return parameter
        parameter = as_declared(name, parameter, self.specs)
        spec = self.specs.get(name)
        if spec is not None:
            value = spec.check(_plain(parameter.value)) if name not in DYNAMIC else \
                _plain(parameter.value)
            if not spec.live and value != _plain(self.get_parameter(name).value):
                raise ParameterError(f'{name} cannot change while the node runs: set it at '
                                     'start (--ros-args -p NAME:=VALUE or a params file)')
        return parameter

    def _on_set_parameters(self, params):
        changes = {p.name: _plain(p.value) for p in params if p.name in self.specs}
        if self.runtime is None:
            # A managed node not configured yet: each value was checked on its own
            # (_checked); configure builds the model of them all, or refuses it.
            return SetParametersResult(successful=True)
        try:
            with self.lock:
                self.runtime.propose(changes)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, params):
        changes = {p.name: _plain(p.value) for p in params if p.name in self.specs}
        if changes and self.runtime is not None:
            with self.lock:
                self.runtime.apply(changes)
                stamp_ns = self._stamp_ns()
            if self.recorder is not None:
                self.recorder.parameter_change(changes, stamp_ns)
            self.get_logger().info('parameters changed: ' + ', '.join(
                f'{k}={v}' for k, v in changes.items()))
