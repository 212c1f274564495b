# Copyright 2026 The gear_vib_sim Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
ROS 2 parameters from the parameter contract (:mod:`gear_vib_sim.physics.params`).

Builds each ``ParameterDescriptor`` (description with unit, inclusive range, read_only) from
a :class:`~gear_vib_sim.physics.params.ParamSpec`, declares them on a node, and turns the
``Parameter`` lists of the set-parameters callbacks into plain dicts.  Shared by the
simulator and monitor nodes.
"""
from __future__ import annotations

import difflib
import math
from typing import Any, Callable, Iterable, Mapping

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..physics.params import check_value, ParameterError, ParamSpec

__all__ = ['descriptor', 'declare_specs', 'plain', 'changes_of', 'result', 'check_changes',
           'coerce_types', 'validated', 'unknown_overrides', 'ours']


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Return the ROS descriptor of one spec: description and unit, range, read_only."""
    text = spec.description
    if spec.unit not in ('', '-', '1'):
        text += f' Unit: {spec.unit}.'
    if not spec.runtime:
        text += f' Read-only while running: {spec.why_fixed}.'
    # dynamic_typing: rclpy's own type check answers "Wrong parameter type" without the
    # parameter's name; with it off, check_value() in the on-set callback rejects a wrong
    # type with a reason that names the parameter (and the pre-set callback below turns
    # an integer for a floating-point parameter into a float, as a user typing 5 means).
    desc = ParameterDescriptor(name=spec.name, description=text, read_only=not spec.runtime,
                               dynamic_typing=True)
    if spec.kind is float and spec.low is not None and spec.high is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
        desc.additional_constraints = f'{spec.low:g} <= value <= {spec.high:g} {spec.unit}'
    elif spec.kind is int and spec.low is not None and spec.high is not None:
        desc.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                           step=1)]
        desc.additional_constraints = f'{int(spec.low)} <= value <= {int(spec.high)}'
    elif spec.choices:
        desc.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return desc


def declare_specs(node: Node, specs: Iterable[ParamSpec],
                  defaults: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """
    Declare every spec on ``node`` and return the checked values.

    Declare every spec on ``node`` (command-line and file overrides apply) and return
    the values, each checked with :func:`check_value` (so NaN or a bad list is refused
    at start-up as well).
    """
    values: dict[str, Any] = {}
    overrides = getattr(node, '_parameter_overrides', {})
    for spec in specs:
        default = (defaults or {}).get(spec.name, spec.default)
        try:
            param = node.declare_parameter(spec.name, default, descriptor(spec))
        except InvalidParameterValueException:
            # rclpy's range check refused a start-up value: say why, in our words
            given = overrides.get(spec.name)
            check_value(spec.name, None if given is None else given.value, {spec.name: spec})
            raise
        values[spec.name] = check_value(spec.name, param.value, {spec.name: spec})
    return values


# parameters rclpy or ROS tools declare on every node
_ROS_OWN = ('use_sim_time', 'qos_overrides.', 'start_type_description_service')


def unknown_overrides(node: Node, known: Iterable[str]) -> list[str]:
    """
    Return one warning per start-up parameter given to ``node`` that no one declares.

    A name none of the package's nodes knows is most likely misspelled: the warning lists
    the closest declared names.  Names other nodes of the package declare (a shared
    parameter file) and the ones rclpy keeps are not reported.
    """
    declared = set(node._parameters) if hasattr(node, '_parameters') else set()
    known = set(known)
    out = []
    for name in sorted(getattr(node, '_parameter_overrides', {})):
        if name in declared or name in known or name.startswith(_ROS_OWN):
            continue
        close = difflib.get_close_matches(name, sorted(declared), n=3, cutoff=0.6)
        hint = f'; did you mean {", ".join(close)}?' if close else ''
        out.append(f'ignored parameter {name!r}: {node.get_name()} has no such parameter{hint}')
    return out


def plain(value: Any) -> Any:
    """Return a parameter value as plain Python (arrays and tuples as lists)."""
    if isinstance(value, tuple) or (hasattr(value, 'tolist') and not isinstance(value, str)):
        return list(value)
    return value


def changes_of(parameters: Iterable[Parameter]) -> dict[str, Any]:
    """{name: python value} of a set-parameters request."""
    return {p.name: plain(p.value) for p in parameters}


def ours(parameters: Iterable[Parameter], known: Iterable[str]) -> list[Parameter]:
    """
    Return the parameters of a request that the node's contract holds.

    Not rclpy's own, such as use_sim_time, which rclpy checks and applies itself.
    """
    known = set(known)
    return [p for p in parameters if p.name in known]


def check_changes(changes: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`check_value` for each change; raises ParameterError (first offender)."""
    return {name: check_value(name, value) for name, value in changes.items()}


def result(error: ParameterError | None = None) -> SetParametersResult:
    """Return a SetParametersResult: successful, or not with the error as the reason."""
    if error is None:
        return SetParametersResult(successful=True)
    return SetParametersResult(successful=False, reason=f'{error.name}: {error.reason}')


def validated(check: Callable[[], Any]) -> SetParametersResult:
    """
    Return the on-set callback's answer for ``check``.

    The on-set callback's answer: run ``check`` (raises ParameterError on bad input)
    and turn its verdict into a SetParametersResult (the reason names the parameter).
    """
    try:
        check()
    except ParameterError as err:
        return result(err)
    return result()


def coerce_types(specs: Mapping[str, ParamSpec]) -> Callable[[list[Parameter]], list[Parameter]]:
    """
    Return a pre-set callback that keeps every parameter of ``specs`` in its declared type.

    An INTEGER value for a floating-point parameter becomes a DOUBLE (``ros2 param set
    NODE load_torque_nm 5`` sends an integer); a DOUBLE with a whole value for an integer
    parameter becomes an INTEGER (``5.0`` for ``5``).  Anything else is left as it is, and
    the on-set callback rejects it with the parameter's name (``5.5`` for an integer).
    """
    def coerce(parameters: list[Parameter]) -> list[Parameter]:
        out = []
        for p in parameters:
            spec = specs.get(p.name)
            if spec is not None and p.type_ == Parameter.Type.INTEGER and spec.kind is float:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            elif (spec is not None and p.type_ == Parameter.Type.DOUBLE and spec.kind is int
                  and math.isfinite(p.value) and float(p.value).is_integer()):
                p = Parameter(p.name, Parameter.Type.INTEGER, int(p.value))
            out.append(p)
        return out
    return coerce
