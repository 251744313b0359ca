"""Declarative ROS parameter schemas: one YAML per node is the single source of its parameters.

A schema file (e.g. ``controller_node/parameters.yaml``) follows generate_parameter_library's
YAML format: one top-level key, the node name, and per parameter ``type`` (bool, int, double,
string, or ``<type>_array``), ``default_value``, ``description``, ``read_only`` and
``validation`` with these of its validators: ``bounds<>: [lo, hi]`` (inclusive), ``gt<>``,
``gt_eq<>``, ``lt<>``, ``lt_eq<>`` (one value each), ``one_of<>: [[choices]]``,
``fixed_size<>: [n]``, ``not_empty<>: []``, ``element_bounds<>: [lo, hi]``,
``lower_element_bounds<>: [lo]``. One departure: ``read_only`` defaults to true here, since
a node that cannot apply a change must refuse it; a parameter with ``read_only: false`` needs
an applier in :meth:`Schema.declare`.

From a schema come the node's typed configuration (a frozen dataclass), the
``ParameterDescriptor``s it declares (description, range, read_only, the choices as
``additional_constraints``), the start-up validation (an unknown name, a wrong type or a
value out of range is one :class:`ParameterError` line), the parameter part of ``--help``,
the default params file under the node's ``config/`` and ``docs/parameters.md``; the last two
are generated (``python -m panda_common.parameters --write``; ``--check`` fails on a stale one).
Checks that involve several parameters or the world (files, the policy's action space) stay
with the node's own configuration code.

ROS-free at import: rclpy is imported inside the functions that need a node.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
import textwrap
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from panda_common.paths import share_dir

if TYPE_CHECKING:
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node

ROOT = share_dir()  # the checkout from source, else share/panda_rl (panda_common.paths)

# node -> (its schema, its generated default params file), relative to ROOT.
SCHEMAS: dict[str, tuple[str, str]] = {
    "sim_bridge": ("sim_bridge/parameters.yaml", "sim_bridge/config/sim_bridge.yaml"),
    "franka_bridge": ("franka_bridge/parameters.yaml", "franka_bridge/config/franka_bridge.yaml"),
    "controller": ("controller_node/parameters.yaml", "controller_node/config/controller.yaml"),
    "policy": ("policy_node/parameters.yaml", "policy_node/config/policy.yaml"),
    "thor_tracker": ("thor_tracker_node/parameters.yaml", "thor_tracker_node/config/thor_tracker.yaml"),
    "vae_encoder": ("vae_encoder_node/parameters.yaml", "vae_encoder_node/config/vae_encoder.yaml"),
    "bag_recorder": ("bags/recorder_parameters.yaml", "bags/config/bag_recorder.yaml"),
    "bag_replay": ("bags/replay_parameters.yaml", "bags/config/bag_replay.yaml"),
    "lift_bridge": ("sim_bridge/lift_bridge_parameters.yaml", "sim_bridge/config/lift_bridge.yaml"),
    "clas_agent": ("clas/agent_parameters.yaml", "clas/config/clas_agent.yaml"),
}
DOCS = "docs/parameters.md"
WILDCARD = "/**"  # a params file section that applies to every node

_SCALARS: dict[str, tuple[type | tuple[type, ...], str]] = {
    "bool": (bool, "a bool"), "int": (int, "an integer"), "double": ((int, float), "a number"),
    "string": (str, "a string"),
}
_ROS_TYPES = {"bool": "BOOL", "int": "INTEGER", "double": "DOUBLE", "string": "STRING"}
TYPES = tuple(_SCALARS) + tuple(f"{t}_array" for t in _SCALARS)
_BOUNDS = {"gt<>": ">", "gt_eq<>": ">=", "lt<>": "<", "lt_eq<>": "<="}
_VALIDATORS = {"bounds<>", *_BOUNDS, "one_of<>", "fixed_size<>", "not_empty<>", "element_bounds<>",
               "lower_element_bounds<>"}
_INT64 = (-2 ** 63, 2 ** 63 - 1)
_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n", "~"}


class ParameterError(ValueError):
    """A parameter the node refuses; the message is the one line the node prints."""


def _scalar(base: str, value: Any, what: str) -> Any:
    types, noun = _SCALARS[base]
    if isinstance(value, bool) != (base == "bool") or not isinstance(value, types):
        raise ParameterError(f"{what} must be {noun}, got {value!r}")
    return float(value) if base == "double" else value


def _fmt(value: Any) -> str:
    """A value as YAML that both PyYAML and rcl's parser read back as the same type."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        return text if "e" not in text and "inf" not in text and "nan" not in text else f"{value:.12f}".rstrip("0")
    if isinstance(value, str):
        plain = re.fullmatch(r"[A-Za-z_/][A-Za-z0-9_/.]*", value) and value.lower() not in _YAML_WORDS
        return value if plain else json.dumps(value)
    return str(value)


@dataclasses.dataclass(frozen=True)
class Entry:
    """One parameter of a schema."""
    name: str
    type: str
    default: Any
    description: str
    read_only: bool = True
    validation: Mapping[str, list] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"parameter {self.name!r}: type must be one of {TYPES}, got {self.type!r}")
        unknown = set(self.validation) - _VALIDATORS
        if unknown:
            raise ValueError(f"parameter {self.name!r}: unknown validators {sorted(unknown)}")
        object.__setattr__(self, "default", self.check(self.default))

    @property
    def is_array(self) -> bool:
        return self.type.endswith("_array")

    @property
    def base(self) -> str:
        return self.type.removesuffix("_array")

    @property
    def choices(self) -> tuple | None:
        return tuple(self.validation["one_of<>"][0]) if "one_of<>" in self.validation else None

    def check(self, value: Any) -> Any:
        """The value in its schema type (ints are doubles where a double is due, arrays are tuples);
        ParameterError when it has the wrong type or breaks a validator."""
        name = self.name
        if self.is_array:
            if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
                raise ParameterError(f"{name} must be a list of {self.base} values, got {value!r}")
            value = tuple(_scalar(self.base, v, f"every element of {name}") for v in value)
            items = value
        else:
            value = _scalar(self.base, value, name)
            items = (value,)
        v = self.validation
        if "fixed_size<>" in v and len(value) != v["fixed_size<>"][0]:
            raise ParameterError(f"{name} needs {v['fixed_size<>'][0]} values, got {len(value)}")
        if "not_empty<>" in v and not value:
            raise ParameterError(f"{name} must not be empty")
        if self.choices is not None and any(x not in self.choices for x in items):
            raise ParameterError(f"{name} must be one of {self.choices}, got {value!r}")
        low, high = self._interval()
        for x in items:
            if low is not None and not (x > low[0] if low[1] else x >= low[0]):
                raise ParameterError(f"{name} must be {self.constraint_text()}, got {value!r}")
            if high is not None and not (x < high[0] if high[1] else x <= high[0]):
                raise ParameterError(f"{name} must be {self.constraint_text()}, got {value!r}")
        return value

    def _interval(self) -> tuple[tuple[float, bool] | None, tuple[float, bool] | None]:
        """(lower, exclusive), (upper, exclusive) of the value or, for an array, of each element."""
        v = self.validation
        bounds = v.get("bounds<>") or v.get("element_bounds<>")
        if bounds:
            return (bounds[0], False), (bounds[1], False)
        if "lower_element_bounds<>" in v:
            return (v["lower_element_bounds<>"][0], False), None
        low = (v["gt<>"][0], True) if "gt<>" in v else (v["gt_eq<>"][0], False) if "gt_eq<>" in v else None
        high = (v["lt<>"][0], True) if "lt<>" in v else (v["lt_eq<>"][0], False) if "lt_eq<>" in v else None
        return low, high

    def constraint_text(self) -> str:
        """What the validators allow, in words ("" when anything of the type goes)."""
        parts = []
        v = self.validation
        if self.choices is not None:
            parts.append("one of " + ", ".join(_fmt(c) for c in self.choices))
        low, high = self._interval()
        each = "each " if self.is_array else ""
        if low is not None and high is not None and not low[1] and not high[1]:
            parts.append(f"{each}in [{_fmt(low[0])}, {_fmt(high[0])}]")
        else:
            if low is not None:
                parts.append(f"{each}{'>' if low[1] else '>='} {_fmt(low[0])}")
            if high is not None:
                parts.append(f"{each}{'<' if high[1] else '<='} {_fmt(high[0])}")
        if "fixed_size<>" in v:
            parts.append(f"{v['fixed_size<>'][0]} values")
        if "not_empty<>" in v:
            parts.append("not empty")
        return ", ".join(parts)

    def descriptor(self) -> ParameterDescriptor:
        """The rcl_interfaces ParameterDescriptor the node declares."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
        from rclpy.parameter import Parameter

        descriptor = ParameterDescriptor(
            name=self.name, type=Parameter.Type[_ROS_TYPES[self.base] + ("_ARRAY" if self.is_array else "")].value,
            description=self.description, additional_constraints=self.constraint_text(),
            read_only=self.read_only)
        low, high = self._interval()
        if not self.is_array and self.base in ("int", "double") and (low or high):
            if self.base == "int":
                lo = _INT64[0] if low is None else int(low[0]) + int(low[1])
                hi = _INT64[1] if high is None else int(high[0]) - int(high[1])
                descriptor.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
            else:
                # ROS ranges are closed: an open end is enforced by check() and named in the constraints.
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=-math.inf if low is None else float(low[0]),
                    to_value=math.inf if high is None else float(high[0]), step=0.0)]
        return descriptor

    def ros_value(self, value: Any) -> Any:
        return list(value) if self.is_array else value


class Schema:
    """The parameters of one node, read from its schema file."""

    def __init__(self, node: str, entries: Iterable[Entry], source: str = "") -> None:
        self.node = node
        self.entries = tuple(entries)
        self.source = source
        self.by_name = {e.name: e for e in self.entries}
        self.config_class = dataclasses.make_dataclass(
            "".join(p.title() for p in node.split("_")) + "Parameters",
            [(e.name, Any, dataclasses.field(default=e.default)) for e in self.entries], frozen=True)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.by_name)

    def defaults(self) -> dict[str, Any]:
        """Name -> default in declaration order (arrays as lists, as a params file has them)."""
        return {e.name: e.ros_value(e.default) for e in self.entries}

    def unknown_error(self, unknown: Iterable[str]) -> ParameterError:
        names = ", ".join(repr(n) for n in sorted(unknown))
        return ParameterError(f"unknown parameter{'s' if ',' in names else ''} {names} "
                              f"(known: {', '.join(self.names)})")

    def config(self, values: Mapping[str, Any]) -> Any:
        """The typed configuration of ``values`` (missing names take their defaults); one
        ParameterError line naming every unknown name, or every bad value."""
        unknown = [n for n in values if n not in self.by_name]
        if unknown:
            raise self.unknown_error(unknown)
        checked, errors = {}, []
        for name, value in values.items():
            try:
                checked[name] = self.by_name[name].check(value)
            except ParameterError as error:
                errors.append(str(error))
        if errors:
            raise ParameterError("; ".join(errors))
        return self.config_class(**checked)

    # --- the node side ---------------------------------------------------------
    def declare(self, node: Node, appliers: Mapping[str, Callable[[Any], None]] | None = None) -> Any:
        """Declare every parameter on the rclpy ``node`` from its overrides (params files, ``-p``)
        and return the typed configuration; ParameterError for an unknown override or a bad value.

        ``appliers``: for each parameter with ``read_only: false``, what applies a new value at run
        time (it may raise ValueError to refuse it); the value is checked against the schema first.
        """
        appliers = dict(appliers or {})
        dynamic = {e.name for e in self.entries if not e.read_only}
        if set(appliers) != dynamic:
            raise TypeError(f"{self.node}: appliers for {sorted(appliers)}, run-time parameters {sorted(dynamic)}")
        builtin = set(node._parameters)  # use_sim_time and the like, declared by rclpy itself
        overrides = {name: p.value for name, p in node._parameter_overrides.items()}
        unknown = [n for n in overrides if n not in self.by_name and n not in builtin
                   and not n.startswith("qos_overrides.")]
        if unknown:
            raise self.unknown_error(unknown)
        config = self.config({n: v for n, v in overrides.items() if n in self.by_name})
        for entry in self.entries:
            node.declare_parameter(entry.name, entry.ros_value(getattr(config, entry.name)),
                                   entry.descriptor(), ignore_override=True)
        if dynamic:
            self._watch(node, appliers)
        return config

    def _watch(self, node: Node, appliers: Mapping[str, Callable[[Any], None]]) -> None:
        from rcl_interfaces.msg import SetParametersResult
        from rclpy.parameter import Parameter

        def coerce(params: list) -> list:
            # An integer where a double is due (`ros2 param set ... 1`) is that double, as at start-up.
            out = []
            for p in params:
                entry = self.by_name.get(p.name)
                if entry is not None and entry.base == "double" and p.type_ in (
                        Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY):
                    p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY if entry.is_array else Parameter.Type.DOUBLE,
                                  [float(v) for v in p.value] if entry.is_array else float(p.value))
                out.append(p)
            return out

        def on_set(params: list) -> SetParametersResult:
            for p in params:
                if p.name not in appliers:
                    continue  # rclpy's own (use_sim_time); read-only ones never get here
                try:
                    appliers[p.name](self.by_name[p.name].check(p.value))
                except (ValueError, TypeError) as error:
                    return SetParametersResult(successful=False, reason=str(error))
            return SetParametersResult(successful=True)

        node.add_pre_set_parameters_callback(coerce)
        node.add_on_set_parameters_callback(on_set)

    # --- generated text ----------------------------------------------------------
    def usage(self, header: str) -> str:
        """``--help``: the node's own header, then every parameter."""
        lines = [header.rstrip(), "", f"ROS parameters (schema {self.source}; defaults in "
                 f"{SCHEMAS.get(self.node, ('', '?'))[1]}; read-only unless marked):"]
        for e in self.entries:
            head = f"  {e.name} ({e.type}, default {_fmt(e.default)}){'' if e.read_only else ', settable at run time'}"
            lines.append(head)
            text = e.description + (f" [{e.constraint_text()}]" if e.constraint_text() else "")
            lines += textwrap.wrap(text, 96, initial_indent="      ", subsequent_indent="      ")
        return "\n".join(lines) + "\n"

    def params_yaml(self) -> str:
        """The node's default params file."""
        out = [f"# Generated from {self.source} by `python -m panda_common.parameters --write`; do not edit.",
               f"# The defaults of {self.node}: ros2 run panda_rl {self.node} --ros-args --params-file "
               f"{SCHEMAS.get(self.node, ('', 'FILE'))[1]}", f"{self.node}:", "  ros__parameters:"]
        for e in self.entries:
            text = e.description + (f" [{e.constraint_text()}]" if e.constraint_text() else "") \
                + ("" if e.read_only else " (settable at run time)")
            out += textwrap.wrap(text, 100, initial_indent="    # ", subsequent_indent="    # ")
            out.append(f"    {e.name}: {_fmt(e.default)}")
        return "\n".join(out) + "\n"

    def markdown(self) -> str:
        cell = lambda s: s.replace("|", "\\|")  # noqa: E731
        out = [f"## {self.node}", "", f"Schema: `{self.source}`; defaults file: "
               f"`{SCHEMAS.get(self.node, ('', '?'))[1]}`.", "",
               "| name | type | default | allowed | run time | description |", "|---|---|---|---|---|---|"]
        for e in self.entries:
            out.append(f"| `{e.name}` | {e.type} | `{cell(_fmt(e.default))}` | {cell(e.constraint_text())} | "
                       f"{'read-only' if e.read_only else 'settable'} | {cell(e.description)} |")
        return "\n".join(out) + "\n"


def load_schema(path: Path, source: str = "") -> Schema:
    """A schema file (the format of the module docstring); ValueError naming what is wrong."""
    data = yaml.safe_load(Path(path).read_text())
    if not isinstance(data, dict) or len(data) != 1:
        raise ValueError(f"{path}: a schema has one top-level key, the node name")
    (node, params), = data.items()
    entries = []
    for name, spec in (params or {}).items():
        if not isinstance(spec, dict) or not {"type", "default_value", "description"} <= set(spec):
            raise ValueError(f"{path}: parameter {name!r} needs type, default_value and description")
        extra = set(spec) - {"type", "default_value", "description", "read_only", "validation"}
        if extra:
            raise ValueError(f"{path}: parameter {name!r} has unknown keys {sorted(extra)}")
        try:
            entries.append(Entry(name, spec["type"], spec["default_value"], " ".join(spec["description"].split()),
                                 bool(spec.get("read_only", True)), spec.get("validation") or {}))
        except ParameterError as error:
            raise ValueError(f"{path}: default of {error}") from None
    return Schema(node, entries, source or str(path))


_loaded: dict[str, Schema] = {}


def schema_for(node: str) -> Schema:
    """The schema of one of the graph's nodes (:data:`SCHEMAS`)."""
    if node not in _loaded:
        from panda_common.paths import data_path  # the checkout, or share/panda_rl when installed
        _loaded[node] = load_schema(data_path(SCHEMAS[node][0]), SCHEMAS[node][0])
    return _loaded[node]


# --- params files ------------------------------------------------------------------
def read_params_file(path: Path) -> dict[str, dict[str, Any]]:
    """A ROS 2 params file as {section: {parameter: value}}, read by rclpy's own reader
    (``parameter_dict_from_yaml_file``); a ``/**`` section is kept under that key. ValueError
    naming what is wrong."""
    from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

    data = yaml.safe_load(Path(path).read_text())
    if not isinstance(data, dict) or not data:
        raise ValueError(f"{path}: not a ROS 2 params file (expected node sections)")
    out: dict[str, dict[str, Any]] = {}
    for section in data:
        try:
            values = parameter_dict_from_yaml_file(str(path), target_nodes=[section])
        except (RuntimeError, TypeError) as error:
            raise ValueError(f"{path}: section {section!r}: {error}") from None
        out[section] = {name: (list(v) if isinstance(v := parameter_value_to_python(msg.value), (list, tuple))
                               or type(v).__name__ == "array" else v) for name, msg in values.items()}
    return out


def node_section(sections: Mapping[str, Mapping[str, Any]], node: str) -> dict[str, Any]:
    """What a params file sets for ``node``: its ``/**`` section overridden by its own."""
    return {**sections.get(WILDCARD, {}), **sections.get(node, {})}


# --- generated files -----------------------------------------------------------------
def generated_files() -> dict[Path, str]:
    """Every file generated from the schemas: path -> what it must contain."""
    files = {ROOT / SCHEMAS[node][1]: schema_for(node).params_yaml() for node in SCHEMAS}
    docs = ["# ROS parameters of the graph's nodes", "",
            "Generated from the schema files by `python -m panda_common.parameters --write`; do not edit.",
            "Every parameter is declared with this description, range or choices and read-only flag",
            "(`ros2 param describe <node> <name>`). A node refuses an unknown parameter, a wrong type or a",
            "value out of range at start-up with one line, `<node>: configuration error: ...`, and exit code 2.",
            ""]
    files[ROOT / DOCS] = "\n".join(docs) + "\n" + "\n".join(schema_for(node).markdown() for node in SCHEMAS)
    return files


def stale_files() -> list[Path]:
    return [path for path, text in generated_files().items() if not path.is_file() or path.read_text() != text]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m panda_common.parameters",
                                     description="Generate the default params files and docs/parameters.md "
                                                 "from the nodes' parameter schemas.")
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", "--write-docs", action="store_true", help="write every generated file")
    group.add_argument("--check", action="store_true", help="exit 1 when a generated file is out of date")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_files()
        for path in stale:
            print(f"out of date: {path.relative_to(ROOT)} (python -m panda_common.parameters --write)",
                  file=sys.stderr)
        return 1 if stale else 0
    for path, text in generated_files().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
