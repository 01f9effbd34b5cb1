"""Node parameters: each with its default, description and range or allowed values.

A node lists its parameters as {name: Param}. `declare` gives each a ParameterDescriptor that
`ros2 param describe` shows (the range as FloatingPointRange or IntegerRange, the allowed
values and array shapes as additional_constraints), and checks the start-up values. At run
time a parameter is either dynamic, applied at once by the node's `on_parameters`, or
read-only, so that `ros2 param set` is refused with the reason instead of reporting a success
that changes nothing. Out-of-range values, values outside the allowed set and malformed arrays
are refused with the reason, at start-up and at run time alike.
"""

from collections.abc import Callable
from dataclasses import dataclass

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)

from qvs_nav.core.geometry.camera import Camera


@dataclass(frozen=True)
class Param:
    """One node parameter."""

    default: object
    description: str
    range: tuple | None = None  # (lowest, highest), inclusive, of an integer or a double
    choices: tuple | None = None  # the values a string may take
    dynamic: bool = False  # applied at once when set at run time; else read-only
    check: Callable | None = None  # value -> the problem with it, or None (arrays)
    constraint: str = ""  # what `check` accepts, for ros2 param describe

    def problem(self, value) -> str | None:
        """Why `value` cannot be taken (None: it can). rclpy checks the type and the range."""
        if self.choices is not None and value not in self.choices:
            return f"{value!r} is not one of {', '.join(map(str, self.choices))}"
        return None if self.check is None else self.check(value)


def descriptor(name: str, param: Param) -> ParameterDescriptor:
    """The descriptor `ros2 param describe` shows: description, range, constraints, read-only."""
    d = ParameterDescriptor(name=name, description=param.description, read_only=not param.dynamic)
    if param.range is not None:
        low, high = param.range
        if isinstance(param.default, bool) or not isinstance(param.default, int | float):
            raise TypeError(f"{name}: a range needs an integer or double parameter")
        if isinstance(param.default, int):
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
            ]
    constraints = []
    if param.choices is not None:
        constraints.append(f"one of: {', '.join(map(str, param.choices))}")
    if param.constraint:
        constraints.append(param.constraint)
    constraints.append("changes at run time" if param.dynamic else "read-only: set at start-up")
    d.additional_constraints = "; ".join(constraints)
    return d


def declare(node, parameters: dict) -> dict:
    """Declare `parameters` ({name: Param}) on `node` with their descriptors; returns {name:
    value}, the overrides given to the node applied. A start-up value that is out of range, not
    an allowed one or malformed raises rclpy's InvalidParameterValueException naming the
    parameter; at run time such a set is refused with the reason, and a successful set of a
    dynamic parameter calls node.on_parameters({name: value}) once the value is set."""

    def validate(changed) -> SetParametersResult:
        for parameter in changed:
            param = parameters.get(parameter.name)
            problem = None if param is None else param.problem(parameter.value)
            if problem:
                return SetParametersResult(successful=False, reason=f"{parameter.name}: {problem}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    values = {}
    for name, param in parameters.items():
        values[name] = node.declare_parameter(name, param.default, descriptor(name, param)).value

    def apply(changed) -> None:
        update = {p.name: p.value for p in changed if p.name in parameters}
        values.update(update)
        if update:
            node.on_parameters(update)

    node.add_post_set_parameters_callback(apply)
    return values


def parameter_help(parameters: dict) -> str:
    """The parameters as `--help` lists them: name, default, range or choices, description."""
    rows = []
    for name, p in parameters.items():
        limits = f" [{p.range[0]}, {p.range[1]}]" if p.range else ""
        limits += f" {{{', '.join(map(str, p.choices))}}}" if p.choices else ""
        mode = "dynamic" if p.dynamic else "read-only"
        rows.append(f"  {name} (default {p.default!r}{limits}, {mode}): {p.description}")
    return "parameters:\n" + "\n".join(rows)


# -- checks of array parameters -------------------------------------------------------------


def camera_problem(value) -> str | None:
    """Why [fx, fy, cx, cy, width, height] is not a camera (None: it is one, or all zero: none)."""
    if len(value) != 6:
        return f"expected 6 numbers fx, fy, cx, cy, width, height, got {len(value)}"
    if not any(value):
        return None
    fx, fy, cx, cy, w, h = value
    if not (fx > 0 and fy > 0 and w >= 1 and h >= 1 and w == int(w) and h == int(h)):
        return f"fx, fy must be positive and width, height whole numbers >= 1, got {list(value)}"
    if not (all(abs(v) < 1e6 for v in value)):
        return f"camera values must be finite and under 1e6, got {list(value)}"
    return None


def camera_parameter(value) -> Camera:
    """The Camera of a `camera` parameter [fx, fy, cx, cy, width, height]."""
    fx, fy, cx, cy, w, h = value
    return Camera(fx, fy, cx, cy, int(w), int(h))


def vector_problem(size: int, low: float, high: float):
    """A check that an array holds `size` numbers within [low, high]."""

    def problem(value) -> str | None:
        if len(value) != size:
            return f"expected {size} numbers, got {len(value)}"
        if not all(low <= v <= high for v in value):
            return f"every value must lie in [{low}, {high}], got {list(value)}"
        return None

    return problem


def camera_mount(description: str) -> Param:
    """The camera link in the robot's base frame, x, y, z (m) roll, pitch, yaw (rad), as both
    ends of cmd_vel take it (servo_controller, sim_camera_robot)."""
    return Param(
        [0.0] * 6, description, check=vector_problem(6, -100.0, 100.0), constraint="6 numbers"
    )


CAMERA = Param(
    [0.0] * 6,
    "fx, fy, cx, cy, width, height of a pinhole camera (pixels), overriding camera/camera_info; "
    "all zero (the default): the intrinsics and lens of camera/camera_info",
    check=camera_problem,
    constraint="6 numbers: all zero, or fx, fy > 0 and whole width and height",
)
