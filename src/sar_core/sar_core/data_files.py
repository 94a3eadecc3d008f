"""Where a data file named in a scenario (``radio.sites_file``, ``world.dem_path``) is found.

``sar-uav`` reads a scenario through ``sar_core.scenario.load_scenario``, which makes such a
relative path absolute against the scenario file's directory. A node started by ``ros2 launch``
or ``ros2 run --params-file`` gets the YAML's value as written (``sites/uma-7site-2km.csv``) and
runs in whatever directory the user is in, so the same relative path is looked up in the
scenario directories too (the installed ``share/sar_tools/config`` first): the file the scenario
means, wherever the node was started.
"""

from __future__ import annotations

from pathlib import Path


def scenario_data_file(path: str | Path) -> Path:
    """``path`` when absolute or found from the working directory, else the first scenario
    directory (``sar_core.scenario.config_dirs``) that holds it, else ``path`` unchanged (the
    reader then refuses it, naming the field)."""
    given = Path(path)
    if given.is_absolute() or given.exists():
        return given
    # Imported here: sar_core.scenario imports sar_core.dem, which uses this module.
    from sar_core.scenario import config_dirs

    for directory in config_dirs():
        if (directory / given).exists():
            return directory / given
    return given
