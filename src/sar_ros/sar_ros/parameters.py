"""ROS parameters declared from the core config dataclasses, read back and guarded on change.

One ROS parameter per documented field (``sar_core.params.field_specs``), named by its dotted
key ("sim.max_speed_mps"), with the field's description, units and accepted range in the
``ParameterDescriptor``. Values are checked by the dataclass itself (``check_fields`` and its
cross-field rules in ``__post_init__``), so a value refused at start or by
``ros2 param set`` is refused with the same ``ConfigError`` text everywhere.

Parameters are declared with ``dynamic_typing`` so that a YAML ``60`` for a float field is
accepted as 60.0; the type is instead checked here against the field default, with a
ConfigError naming the field.

Usage in a node::

    self.params = ConfigParameters(self, [ConfigSection(WorldConfig, "world.", read_only=True),
                                          ConfigSection(SimConfig, "sim.")])
    sim = self.params.get(SimConfig)          # the current, validated config
    self.params.add_listener(self._on_config)  # called after an accepted change
"""

from __future__ import annotations

import array
import dataclasses
import difflib
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, TypeVar

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sar_core.errors import ConfigError
from sar_core.params import accepted_text, field_specs, from_flat, to_flat
from sar_core.scenario import unknown_section_reason

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class ConfigSection:
    """A config dataclass and the parameter prefix ("sim.") its fields are declared under.

    ``read_only`` sections (for example the world of a node that built its arrays at start)
    are refused by rclpy on any change after start.
    """

    cls: type
    prefix: str
    read_only: bool = False


def descriptor_for(field: dataclasses.Field, read_only: bool = False) -> ParameterDescriptor:
    """The ParameterDescriptor of one config field: description, units and accepted range."""
    meta = field.metadata
    units = meta.get("units", "")
    description = meta["description"] + (f" [{units}]" if units else "")
    constraints = f"accepted: {accepted_text(meta)}" if not _is_text(field) else "free text"
    if units:
        constraints = f"units: {units}; {constraints}"
    return ParameterDescriptor(
        description=description,
        additional_constraints=constraints,
        read_only=read_only,
        dynamic_typing=True,
    )


def _is_text(field: dataclasses.Field) -> bool:
    return isinstance(_default_of(field), str) and not field.metadata.get("choices")


def _default_of(field: dataclasses.Field) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    return field.default_factory()  # type: ignore[misc]


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def coerce_value(name: str, value: Any, field: dataclasses.Field) -> Any:
    """``value`` converted to the type of ``field``'s default, or a ConfigError naming ``name``.

    Integers are accepted for float fields (YAML ``60`` for ``60.0``), lists for list fields
    (rclpy may hand arrays over as ``array.array``); nothing else is converted.
    """
    default = _default_of(field)
    if isinstance(value, (array.array, tuple)):
        value = list(value)
    accepted = accepted_text(field.metadata)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(name, value, "true or false")
        return value
    if isinstance(default, int):
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(name, value, f"an integer; {accepted}")
        return value
    if isinstance(default, float):
        if not _is_number(value):
            raise ConfigError(name, value, accepted)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(name, value, "a string" if _is_text(field) else accepted)
        return value
    if isinstance(default, list):
        if not isinstance(value, list) or not all(_is_number(v) for v in value):
            raise ConfigError(name, value, accepted)
        if any(isinstance(d, float) for d in default) or not default:
            return [float(v) for v in value]
        if not all(isinstance(v, int) for v in value):
            raise ConfigError(name, value, f"integers; {accepted}")
        return value
    return value


def _fields_by_name(cls: type, prefix: str) -> dict[str, dataclasses.Field]:
    return {prefix + f.name: f for f in field_specs(cls)}


def declare_config(node: Node, cls: type, prefix: str, read_only: bool = False) -> None:
    """Declare one parameter per documented field of ``cls``, with its default."""
    node.declare_parameters(
        "",
        [
            (name, _default_of(f), descriptor_for(f, read_only))
            for name, f in _fields_by_name(cls, prefix).items()
        ],
    )


def read_config(node: Node, cls: type[T], prefix: str) -> T:
    """Build ``cls`` from the node's current parameter values (raises ConfigError)."""
    flat = {
        name: coerce_value(name, node.get_parameter(name).value, f)
        for name, f in _fields_by_name(cls, prefix).items()
    }
    return from_flat(cls, flat, prefix)


def candidate_config(current: T, prefix: str, changes: Mapping[str, Any]) -> T:
    """``current`` with ``changes`` (dotted keys under ``prefix``) applied and validated.

    Raises ConfigError with the field named, as the dataclass or ``coerce_value`` words it.
    """
    fields = _fields_by_name(type(current), prefix)
    flat = to_flat(current, prefix)
    for name, value in changes.items():
        flat[name] = coerce_value(name, value, fields[name]) if name in fields else value
    return from_flat(type(current), flat, prefix)


def check_no_unknown_overrides(node: Node, sections: Sequence[ConfigSection]) -> None:
    """Refuse an override (``--params-file`` / ``-p``) under a section's prefix that names no field.

    rclpy keeps such a value to itself (an undeclared parameter is never applied), so a
    misspelt ``sim.max_sped_mps`` would otherwise be lost without a word. Keys under the other
    sections of the project are left alone (the scenario files give every node every section);
    a key under a section of no node (``strategc.gamma``) is logged as a warning.
    """
    # rclpy exposes no public accessor for the overrides it was started with.
    overrides: Mapping[str, Parameter] = getattr(node, "_parameter_overrides", {})
    fields_of = {section.prefix: _fields_by_name(section.cls, section.prefix) for section in sections}
    for name in sorted(overrides):
        reason = unknown_section_reason(name)
        if reason is not None:
            # Another program's section is possible in a shared file: a warning, not a refusal.
            node.get_logger().warning(f"parameter {name} is ignored: not {reason}")
        for section in sections:
            fields = fields_of[section.prefix]
            if not name.startswith(section.prefix) or name in fields:
                continue
            close = difflib.get_close_matches(name, list(fields), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ConfigError(name, overrides[name].value, f"a parameter of {section.prefix}*{hint}; "
                              f"the section has {', '.join(sorted(fields))}")


class ConfigParameters:
    """Declares the parameters of several config sections on a node and guards their changes.

    Built in the node's ``__init__``: refuses an override that names no field of a section,
    declares every field, reads the overrides (from ``--params-file`` / ``-p``) into validated
    configs (a bad value raises ConfigError, so the node refuses to start), then installs an
    on-set callback that refuses a bad change with the ConfigError text as the reason, and a
    post-set callback that swaps in the new config and tells the listeners.
    """

    def __init__(self, node: Node, sections: Sequence[ConfigSection]) -> None:
        self._node = node
        self._sections = tuple(sections)
        self._listeners: list[Callable[[Any], None]] = []
        check_no_unknown_overrides(node, self._sections)
        for section in self._sections:
            declare_config(node, section.cls, section.prefix, section.read_only)
        self._configs: dict[type, Any] = {
            s.cls: read_config(node, s.cls, s.prefix) for s in self._sections
        }
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def get(self, cls: type[T]) -> T:
        """The current validated config of section ``cls``."""
        return self._configs[cls]

    def add_listener(self, callback: Callable[[Any], None]) -> None:
        """Call ``callback(new_config)`` after each accepted change of a section."""
        self._listeners.append(callback)

    def _changes_by_section(self, parameters: Iterable[Parameter]) -> dict[ConfigSection, dict[str, Any]]:
        changes: dict[ConfigSection, dict[str, Any]] = {}
        for parameter in parameters:
            for section in self._sections:
                if parameter.name.startswith(section.prefix):
                    changes.setdefault(section, {})[parameter.name] = parameter.value
        return changes

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        # Parameters outside our sections (use_sim_time, node-specific ones) are left to
        # rclpy and to the node's own callbacks.
        try:
            for section, changes in self._changes_by_section(parameters).items():
                candidate_config(self._configs[section.cls], section.prefix, changes)
        except ConfigError as err:
            self._node.get_logger().warning(f"refused parameter change: {err}")
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply(self, parameters: list[Parameter]) -> None:
        for section, changes in self._changes_by_section(parameters).items():
            config = candidate_config(self._configs[section.cls], section.prefix, changes)
            self._configs[section.cls] = config
            self._node.get_logger().info(
                "parameters changed: " + ", ".join(f"{k}={v!r}" for k, v in changes.items())
            )
            for listener in self._listeners:
                listener(config)
