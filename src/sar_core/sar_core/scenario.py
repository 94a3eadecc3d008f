"""Scenario files: ROS 2 parameter YAML under ``config/``, one file per scenario.

A scenario file applies to every node (``/**:``) or to named nodes, each with a
``ros__parameters`` mapping whose nested sections (``world:``, ``radio:``, ...) flatten to the
dotted parameter names that the config dataclasses use (``world.seed``).

A scenario NAME (``1800mhz-15pct``) is looked up as ``<NAME>.yaml`` in, in this order:

1. the directory ``$SAR_UAV_CONFIG_DIR``, when set;
2. the installed ``share/sar_tools/config`` of the ament index (after ``colcon build``);
3. the repository's ``config/`` beside ``src/`` (when running from a checkout).

A relative ``world.dem_path`` or ``radio.sites_file`` is taken relative to the scenario file's
directory (``matplotlib:NAME``, a file of matplotlib's sample data, is left as it is).
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import yaml

from sar_core.dem import MATPLOTLIB_SCHEME
from sar_core.errors import ConfigError
from sar_core.params import from_flat
from sar_core.world import WorldConfig

T = TypeVar("T")

# The sections a scenario file may hold: one per config dataclass of the nodes (docs/*.md has
# each). A key under any other section is a misspelling that no node would ever apply.
SECTIONS = (
    "world", "radio", "strategic", "store", "coverage", "radio_estimate", "online", "proposal",
    "arbiter", "mission", "sim", "mavlink", "search", "ground_link",
)
# Dotted parameters of ROS itself that a parameter file may also set.
ROS_PREFIXES = ("qos_overrides",)

# The shipped scenarios of the paper's evaluation (Table II, Fig. 4 and 5): 900 MHz / 5 %,
# 1800 MHz / 15 % and 2100 MHz / 30 % obstacles.
PAPER_SCENARIOS = ("900mhz-5pct", "1800mhz-15pct", "2100mhz-30pct")
CONFIG_DIR_ENV = "SAR_UAV_CONFIG_DIR"
SHARE_PACKAGE = "sar_tools"
PARAMS_KEY = "ros__parameters"
SUFFIX = ".yaml"
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario: its flat parameters and the world config they define."""

    name: str
    path: Path
    flat: dict[str, Any]
    world: WorldConfig

    def section(self, cls: type[T], prefix: str) -> T:
        """The config dataclass ``cls`` built from the keys under ``prefix`` (e.g. ``"radio."``)."""
        return from_flat(cls, self.flat, prefix)


def config_dirs() -> list[Path]:
    """Directories searched for scenario names, in order (only those that exist)."""
    dirs: list[Path] = []
    env_dir = os.environ.get(CONFIG_DIR_ENV)
    if env_dir:
        dirs.append(Path(env_dir))
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            dirs.append(Path(get_package_share_directory(SHARE_PACKAGE)) / "config")
        except (PackageNotFoundError, OSError, ValueError):
            pass
    except ImportError:
        pass
    repo_config = _repository_config_dir()
    if repo_config is not None:
        dirs.append(repo_config)
    unique: list[Path] = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in [u.resolve() for u in unique]:
            unique.append(d)
    return unique


def _repository_config_dir() -> Path | None:
    # Walk up from this file (through the symlinked install, to the source tree) to the
    # directory that holds both src/ and config/.
    for start in (Path(__file__).resolve(), Path(__file__).absolute()):
        for parent in start.parents:
            if (parent / "config").is_dir() and (parent / "src").is_dir():
                return parent / "config"
    return None


def list_scenarios() -> list[str]:
    """Names of every scenario found in the search directories, sorted."""
    return sorted({p.stem for d in config_dirs() for p in d.glob("*" + SUFFIX)})


def find_scenario(name_or_path: str | os.PathLike[str]) -> Path:
    """The file of a scenario given by an existing path or by a name."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    name = str(name_or_path)
    if not (path.suffix or os.sep in name):
        for d in config_dirs():
            candidate = d / (name + SUFFIX)
            if candidate.is_file():
                return candidate
    names = list_scenarios()
    raise ConfigError(
        "scenario", name,
        ("one of " + ", ".join(names) if names else "a scenario name (none found)")
        + " or the path of a scenario .yaml file",
    )


def parse_parameters(text: str, source: str) -> dict[str, Any]:
    """Flat ``{"section.name": value}`` parameters of a ROS 2 parameter YAML text.

    Every ``ros__parameters`` mapping found under the node keys (``/**``, ``node_name`` or a
    nested namespace) is flattened; a key given two different values is refused.
    """
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError("scenario", source, f"valid YAML ({_one_line(error)})") from error
    sections: list[Mapping[str, Any]] = []
    if isinstance(document, Mapping):
        _collect_parameter_sections(document, sections)
    if not sections:
        raise ConfigError(
            "scenario", source,
            f"a ROS 2 parameter file: '/**:' (or a node name) holding '{PARAMS_KEY}:'",
        )
    flat: dict[str, Any] = {}
    for section in sections:
        for key, value in flatten(section).items():
            _check_parameter_value(key, value)
            if key in flat and flat[key] != value:
                raise ConfigError(key, value, f"one value per scenario (also given {flat[key]!r})")
            flat[key] = value
    return flat


def unknown_section_reason(key: str) -> str | None:
    """Why the dotted parameter ``key`` belongs to no section of the project, or None if it does.

    Undotted keys (``use_sim_time``) and ROS's own prefixes are left alone.
    """
    if "." not in key:
        return None
    section = key.split(".", 1)[0]
    if section in SECTIONS or section in ROS_PREFIXES:
        return None
    close = difflib.get_close_matches(section, SECTIONS, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return f"a key of one of the sections {', '.join(SECTIONS)}{hint}"


def check_sections(flat: Mapping[str, Any]) -> None:
    """Refuse a key under a section that no node has (a misspelt ``strategc.gamma``)."""
    for key in sorted(flat):
        reason = unknown_section_reason(key)
        if reason is not None:
            raise ConfigError(key, flat[key], reason)


def _check_parameter_value(key: str, value: Any) -> None:
    """Refuse what no ROS parameter can hold: nested lists, integers beyond 64 bits."""
    items = value if isinstance(value, list) else [value]
    for item in items:
        if isinstance(item, (list, Mapping)):
            raise ConfigError(key, value, "a value or a list of values (a ROS parameter cannot nest them)")
        if isinstance(item, int) and not isinstance(item, bool) and not INT64_MIN <= item <= INT64_MAX:
            raise ConfigError(key, value, "integers within the 64-bit range of a ROS parameter")


def _collect_parameter_sections(node: Mapping[str, Any], out: list[Mapping[str, Any]]) -> None:
    for key, value in node.items():
        if not isinstance(value, Mapping):
            continue
        if key == PARAMS_KEY:
            out.append(value)
        else:
            _collect_parameter_sections(value, out)


def flatten(
    mapping: Mapping[str, Any], prefix: str = "", _enclosing: tuple[int, ...] = ()
) -> dict[str, Any]:
    """Nested mappings to dotted keys: ``{"world": {"seed": 1}}`` -> ``{"world.seed": 1}``.

    A mapping that contains itself (a recursive YAML alias, ``&a {x: *a}``) is refused.
    """
    enclosing = (*_enclosing, id(mapping))
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            if id(value) in enclosing:
                raise ConfigError(
                    name, "<recursive alias>", "a tree of mappings (no alias of an enclosing one)"
                )
            flat.update(flatten(value, name + ".", enclosing))
        else:
            flat[name] = value
    return flat


def load_scenario(name_or_path: str | os.PathLike[str]) -> Scenario:
    """Load a scenario by name (see the module docstring for where it is looked up) or by path."""
    path = find_scenario(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError("scenario", str(path), f"a readable text file ({_one_line(error)})") from error
    flat = parse_parameters(text, str(path))
    check_sections(flat)
    if "world.bs_xy_m" in flat and ({"world.bs_lat_deg", "world.bs_lon_deg"} & flat.keys()):
        # The config can only see a bs_xy_m that differs from its default; the file says more.
        raise ConfigError("world.bs_xy_m", flat["world.bs_xy_m"],
                          "left out when world.bs_lat_deg/bs_lon_deg give the site (one form only)")
    dem_path = flat.get("world.dem_path")
    if (isinstance(dem_path, str) and dem_path and not Path(dem_path).is_absolute()
            and not dem_path.startswith(MATPLOTLIB_SCHEME)):
        # resolve(): through a symlinked install, to the directory the file really lives in.
        try:
            flat["world.dem_path"] = str((path.resolve().parent / dem_path).resolve())
        except (OSError, ValueError) as error:  # a NUL byte, a name too long...
            raise ConfigError("world.dem_path", dem_path, f"a file path ({_one_line(error)})") from error
    sites_file = flat.get("radio.sites_file")
    if isinstance(sites_file, str) and sites_file and not Path(sites_file).is_absolute():
        try:
            flat["radio.sites_file"] = str((path.resolve().parent / sites_file).resolve())
        except (OSError, ValueError) as error:
            raise ConfigError("radio.sites_file", sites_file, f"a file path ({_one_line(error)})") from error
    return Scenario(name=path.stem, path=path, flat=flat, world=from_flat(WorldConfig, flat, "world."))


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())
