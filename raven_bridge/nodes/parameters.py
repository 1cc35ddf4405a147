"""Declared parameters of the Raven nodes: every one with a description, its unit and its range.

A :class:`ParameterSpec` says what a parameter means and whether a change at run time is
applied (``read_only=False``) or refused by rclpy (``read_only=True``), so that
``ros2 param describe`` tells the truth and a change is never silently ignored. A double
parameter set live with an integer literal (``ros2 param set … servo_timeout 1``) is taken as
that double; at start-up an integer for a double is refused with a message saying so.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: default, meaning (with unit), inclusive range, and if it is live."""

    default: Any
    description: str
    low: float | int | None = None
    high: float | int | None = None
    read_only: bool = True

    def descriptor(self, name: str) -> ParameterDescriptor:
        live = "applied live" if not self.read_only else "read-only: set at start-up"
        descriptor = ParameterDescriptor(
            name=name, description=f"{self.description} ({live})", read_only=self.read_only
        )
        if self.low is not None and isinstance(self.default, float):
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(self.low), to_value=float(self.high))
            ]
        elif self.low is not None and isinstance(self.default, int):
            descriptor.integer_range = [
                IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)
            ]
        return descriptor


def _doubles_from_integers(specs: Mapping[str, ParameterSpec]):
    """A pre-set callback turning integer values of double parameters into doubles."""

    def convert(parameters: list[Parameter]) -> list[Parameter]:
        converted = []
        for parameter in parameters:
            spec = specs.get(parameter.name)
            value = parameter.value
            if spec is not None and isinstance(spec.default, float) and type(value) is int:
                parameter = Parameter(parameter.name, Parameter.Type.DOUBLE, float(value))
            elif (spec is not None and isinstance(spec.default, list) and spec.default
                  and isinstance(spec.default[0], float)
                  and parameter.type_ == Parameter.Type.INTEGER_ARRAY):
                parameter = Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                                      [float(v) for v in value])
            converted.append(parameter)
        return converted

    return convert


def declare_parameters(node: Any, specs: Mapping[str, ParameterSpec]) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` with their descriptors; return the values in force.

    Call it once per node: rclpy joins the lists that several pre-set callbacks return.

    Raises ValueError naming the parameter when a value at start-up has the wrong type or lies
    outside its range.
    """
    node.add_pre_set_parameters_callback(_doubles_from_integers(specs))
    values = {}
    for name, spec in specs.items():
        try:
            values[name] = node.declare_parameter(name, spec.default,
                                                  spec.descriptor(name)).value
        except InvalidParameterTypeException as error:
            kind = {float: "a double", int: "an integer", str: "a string", bool: "a bool"}.get(
                type(spec.default), "a list")
            raise ValueError(f"{name}: must be {kind} like {spec.default!r} (write 1.0, not 1, "
                             f"for a double): {spec.description}") from error
        except InvalidParameterValueException as error:
            raise ValueError(f"{name}: {spec.description}: {error}") from error
    return values
