"""``sar-uav mission --mavlink CONNECTION``: the mission's vehicle is an autopilot, not uav_sim.

``mavlink_spec`` turns a simulated mission into one flown through ``sar_sim``'s
``mavlink_bridge`` (docs/mavlink.md) connected to the ArduPilot or PX4 autopilot (or the
``autopilot_emulator``) at CONNECTION. The planner nodes are started exactly as for a
simulated mission; what changes:

* the vehicle process is ``mavlink_bridge`` with ``mavlink.connection`` = CONNECTION (other
  ``mavlink.*`` parameters come from the scenario file, like every other section);
* wall time: a real vehicle gives no ``/clock``, so every node runs with ``use_sim_time``
  false and ``--speed-factor`` does not apply;
* the goal is sent once the bridge reports ``ready`` (airborne at the take-off altitude),
  and the mission ends with the bridge's error as soon as it reports ``failed``,
  ``link_lost`` or ``overridden``;
* the link is the autopilot's RADIO_STATUS when it reports one, else the radio model at the
  reported position (hardware in the loop); ``vehicle_report`` says which one was in use.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from sar_core.errors import ConfigError
from sar_sim.mavlink_config import check_connection

from sar_tools.mission import SIM_NODE, MissionSpec, VehicleCheck

BRIDGE = ("sar_sim", "mavlink_bridge")
BRIDGE_NODE = BRIDGE[1]
BRIDGE_READY_STATE = "ready"
BRIDGE_FAILED_STATES = frozenset({"failed", "link_lost", "overridden"})
SIMULATED_LINK = "uav_sim radio model (simulated vehicle)"


def mavlink_spec(spec: MissionSpec, connection: str) -> MissionSpec:
    """``spec`` with uav_sim replaced by mavlink_bridge on ``connection``, in wall time."""
    check_connection("--mavlink", connection)
    if SIM_NODE in spec.parameters:
        raise ConfigError("--speed-factor", spec.parameters[SIM_NODE], "no sim.* option with --mavlink")
    nodes = (BRIDGE, *(node for node in spec.nodes if node[1] != SIM_NODE))
    bridge_parameters = {**spec.parameters.get(BRIDGE_NODE, {}), "mavlink.connection": connection}
    return replace(
        spec,
        nodes=nodes,
        common={**spec.common, "use_sim_time": False},
        parameters={**spec.parameters, BRIDGE_NODE: bridge_parameters},
        vehicle_check=VehicleCheck(BRIDGE_NODE, BRIDGE_READY_STATE, BRIDGE_FAILED_STATES),
    )


def vehicle_report(connection: str | None, vehicle_status: Mapping[str, str]) -> dict[str, Any]:
    """The ``vehicle`` section of the mission report: what flew and where the link came from."""
    if connection is None:
        return {"kind": "simulator", "link_source": SIMULATED_LINK}
    return {
        "kind": "mavlink",
        "connection": connection,
        "autopilot": vehicle_status.get("autopilot", ""),
        "frame": vehicle_status.get("frame", ""),
        "link_source": vehicle_status.get("link_source", ""),
        "bridge_state": vehicle_status.get("state", ""),
        "bridge_error": vehicle_status.get("last_error", ""),
    }


def vehicle_line(vehicle: Mapping[str, Any]) -> str:
    """The summary line of the ``vehicle`` section."""
    if vehicle["kind"] == "simulator":
        return f"  vehicle        uav_sim; link: {vehicle['link_source']}"
    autopilot = vehicle["autopilot"] or "no autopilot heard"
    frame = f", {vehicle['frame']} frame" if vehicle.get("frame") else ""
    return (f"  vehicle        {autopilot} via mavlink_bridge on {vehicle['connection']} "
            f"(bridge {vehicle['bridge_state'] or '?'}{frame}); link: {vehicle['link_source'] or 'none'}")
