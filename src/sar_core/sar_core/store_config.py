"""Where the agent nodes keep their Q-tables (ROS parameters ``store.*``).

Both agent nodes read the same ``store.directory``: the strategic agent keeps one table per
goal cell there, the coverage agent one per band (``sar_core.qtable_store`` file names).
"""

from __future__ import annotations

from dataclasses import dataclass

from sar_core.params import check_fields, spec

PREFIX = "store."


@dataclass(frozen=True)
class StoreConfig:
    """The Q-table store of the agent nodes."""

    directory: str = spec(
        "", "Directory of the Q-table store (tables are loaded when valid, else trained and saved); "
        "empty = train in memory and keep nothing",
    )

    def __post_init__(self) -> None:
        check_fields(self, PREFIX)
