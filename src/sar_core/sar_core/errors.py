"""The one error type for bad user input: it names the field, the value given and what is accepted."""

from __future__ import annotations

from typing import Any


class ConfigError(ValueError):
    """A configuration or input value was refused.

    The message always has the form ``<field>: got <value>; accepted: <accepted>`` so
    that a user (or a ROS parameter callback) can show it as one clear line.
    """

    def __init__(self, field: str, value: Any, accepted: str) -> None:
        self.field = field
        self.value = value
        self.accepted = accepted
        super().__init__(f"{field}: got {value!r}; accepted: {accepted}")
