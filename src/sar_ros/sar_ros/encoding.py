"""Converters between standard ROS messages and the plain values the pure modules use.

Encodings (docs/ros-sim.md):

* a *named vector* is a ``sensor_msgs/JointState`` used as a stamped ``{name: value}``
  record: ``name[i]`` labels ``position[i]``;
* ``link``: a named vector with names ``["snr_db", "rsrp_dbm"]``, stamped with the stamp
  of the pose it was measured at; in a network (``radio.sites_file``) also ``sinr_db`` and
  ``serving_cell`` (the serving sector's row of the sites file, a whole number);
* a *proposal*: names = action names, position = Q-values of all actions, effort = 1.0 for
  the proposed action and 0.0 elsewhere, velocity = the state it answers as six whole
  numbers: the cell of the pose ``[i, j, k]`` then the goal cell ``[gi, gj, gk]``; stamped
  with the pose it answers;
* ``status``: a ``diagnostic_msgs/DiagnosticArray`` with one DiagnosticStatus named after
  the node; non-string values are JSON-encoded (``true``, ``[1.0, 2.0, 3.0]``).

Decoders raise ``ConfigError`` naming the offending message field, so that a node can log
the reason and count the refusal.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from sar_core.errors import ConfigError
from sar_core.grid import Grid
from sensor_msgs.msg import JointState

from sar_ros.topics import BASE_FRAME, MAP_FRAME

NS_PER_S = 1_000_000_000
LINK_NAMES: tuple[str, str] = ("snr_db", "rsrp_dbm")
# Entries of ``link`` in a network only (issue 13): absent for the paper's single site.
LINK_NETWORK_NAMES: tuple[str, str] = ("sinr_db", "serving_cell")


def stamp_to_ns(stamp: Time) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds (the pairing key of stamps)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0) as a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


# --- named vectors -------------------------------------------------------------------------

def encode_named_vector(
    stamp: Time, names: Sequence[str], values: Sequence[float], frame_id: str = MAP_FRAME
) -> JointState:
    """A JointState carrying ``values`` labelled by ``names`` (same length)."""
    if len(names) != len(values):
        raise ConfigError("name", list(names), f"as many names as values ({len(values)})")
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def decode_named_vector(msg: JointState) -> dict[str, float]:
    """``{name: position}`` of a named-vector JointState."""
    if len(msg.name) != len(msg.position):
        raise ConfigError("position", list(msg.position), f"one value per name ({len(msg.name)} names)")
    if len(set(msg.name)) != len(msg.name):
        raise ConfigError("name", list(msg.name), "distinct names")
    return {name: float(value) for name, value in zip(msg.name, msg.position, strict=True)}


@dataclass(frozen=True)
class LinkSample:
    """Link quality measured at the UAV: SNR (dB) and RSRP (dBm) at the pose stamped ``stamp_ns``;
    in a network also the serving sector's SINR (dB, NaN without a network) and index (-1 without)."""

    stamp_ns: int
    snr_db: float
    rsrp_dbm: float
    sinr_db: float = math.nan
    serving_cell: int = -1

    def quality_db(self, quantity: str) -> float:
        """The entry that decides outage (``sar_core.link_quality.quality_name``): SINR or SNR."""
        return self.sinr_db if quantity == "sinr_db" else self.snr_db

    @property
    def outage_quantity_db(self) -> float:
        """The SINR when the sample carries one (a network), else the SNR: for readers that do
        not know the scenario's radio section (the mission runner, a bag's replay)."""
        return self.snr_db if math.isnan(self.sinr_db) else self.sinr_db


def encode_link(
    stamp: Time, snr_db: float, rsrp_dbm: float,
    sinr_db: float | None = None, serving_cell: int | None = None,
) -> JointState:
    """The ``link`` message; ``sinr_db`` and ``serving_cell`` are given together, in a network."""
    if (sinr_db is None) != (serving_cell is None):
        raise ConfigError("serving_cell", serving_cell, "given together with sinr_db (a network)")
    if sinr_db is None:
        return encode_named_vector(stamp, LINK_NAMES, (snr_db, rsrp_dbm))
    return encode_named_vector(
        stamp, LINK_NAMES + LINK_NETWORK_NAMES, (snr_db, rsrp_dbm, sinr_db, float(serving_cell))
    )


def _check_frame(msg: JointState, frame_id: str) -> None:
    if msg.header.frame_id != frame_id:
        raise ConfigError("header.frame_id", msg.header.frame_id, repr(frame_id))


def decode_link(msg: JointState) -> LinkSample:
    """The LinkSample of a ``link`` message: frame ``map``, SNR and RSRP present and finite.

    An infinite SNR is refused like a NaN: no receiver measures one, and downstream
    (the coverage estimate, the outage count) it would poison every average it enters.
    """
    values = decode_named_vector(msg)
    missing = [n for n in LINK_NAMES if n not in values]
    if missing:
        raise ConfigError("name", list(msg.name), f"names including {', '.join(LINK_NAMES)}")
    for name in LINK_NAMES:
        if not math.isfinite(values[name]):
            raise ConfigError(f"link.{name}", values[name], "a finite number (not NaN or inf)")
    _check_frame(msg, MAP_FRAME)
    sinr_db, serving_cell = math.nan, -1
    if "sinr_db" in values or "serving_cell" in values:
        for name in LINK_NETWORK_NAMES:
            if name not in values:
                raise ConfigError("name", list(msg.name), "sinr_db and serving_cell together")
        sinr_db, cell = values["sinr_db"], values["serving_cell"]
        # A sector saturated in interference can have SINR -inf only in theory (the noise is
        # always there): refuse it like a NaN.
        if not math.isfinite(sinr_db):
            raise ConfigError("link.sinr_db", sinr_db, "a finite number (not NaN or inf)")
        if not (math.isfinite(cell) and cell >= 0 and cell == int(cell)):
            raise ConfigError("link.serving_cell", cell, "a whole number >= 0 (the sector index)")
        serving_cell = int(cell)
    return LinkSample(
        stamp_to_ns(msg.header.stamp), values["snr_db"], values["rsrp_dbm"], sinr_db, serving_cell
    )


# --- proposals -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Proposal:
    """An agent's answer for one state: Q-values of every action and the action it proposes."""

    stamp_ns: int
    action_names: tuple[str, ...]
    q_values: npt.NDArray[np.float64]
    action: int
    """Index into ``action_names`` / ``q_values`` of the proposed action."""
    cell: tuple[int, int, int]
    """The cell (i, j, k) of the pose the proposal answers."""
    goal: tuple[int, int, int]
    """The goal cell of the table it comes from: with ``cell``, the state its Q-values are of."""


def encode_proposal(
    stamp: Time, action_names: Sequence[str], q_values: npt.ArrayLike, action: int,
    cell: Sequence[int], goal: Sequence[int],
) -> JointState:
    """The JointState of a proposal (see the module docstring)."""
    q = np.asarray(q_values, dtype=np.float64)
    if q.shape != (len(action_names),):
        raise ConfigError("q_values", q.tolist(), f"one value per action ({len(action_names)})")
    if not 0 <= int(action) < len(action_names):
        raise ConfigError("action", action, f"an action index in [0, {len(action_names)})")
    for name, value in (("cell", cell), ("goal", goal)):
        if len(value) != 3 or any(int(v) != v or v < 0 for v in value):
            raise ConfigError(name, list(value), "three whole numbers >= 0 (i, j, k)")
    msg = encode_named_vector(stamp, action_names, q.tolist())
    msg.effort = [1.0 if i == int(action) else 0.0 for i in range(len(action_names))]
    msg.velocity = [float(v) for v in (*cell, *goal)]
    return msg


def decode_proposal(msg: JointState, action_names: Sequence[str] | None = None) -> Proposal:
    """The Proposal of a JointState; ``action_names`` (if given) must match its names in order.

    Q-values must be finite: the decision rule refuses a row with NaN or inf, so such a
    proposal is refused here, where the node counts it, and never reaches the rule.
    """
    if action_names is not None and list(msg.name) != list(action_names):
        raise ConfigError("name", list(msg.name), "the action names " + ", ".join(action_names))
    q = np.asarray(list(decode_named_vector(msg).values()), dtype=np.float64)
    if not np.all(np.isfinite(q)):
        raise ConfigError("position", q.tolist(), "finite Q-values (no NaN or inf)")
    effort = list(msg.effort)
    if len(effort) != len(msg.name) or sorted(effort) != [0.0] * (len(effort) - 1) + [1.0]:
        raise ConfigError("effort", effort, "1.0 for exactly one action and 0.0 for the others")
    state = list(msg.velocity)
    if len(state) != 6 or not all(math.isfinite(v) and v >= 0.0 and v == int(v) for v in state):
        raise ConfigError("velocity", state, "six whole numbers >= 0: cell i, j, k, then goal i, j, k")
    cell = (int(state[0]), int(state[1]), int(state[2]))
    goal = (int(state[3]), int(state[4]), int(state[5]))
    _check_frame(msg, MAP_FRAME)
    return Proposal(
        stamp_ns=stamp_to_ns(msg.header.stamp),
        action_names=tuple(msg.name),
        q_values=q,
        action=effort.index(1.0),
        cell=cell,
        goal=goal,
    )


# --- poses ---------------------------------------------------------------------------------

def encode_pose(stamp: Time, position_m: npt.ArrayLike, frame_id: str = MAP_FRAME) -> PoseStamped:
    """A PoseStamped at ``position_m`` (ENU, metres) with identity orientation."""
    x, y, z = (float(v) for v in np.asarray(position_m, dtype=np.float64))
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
    msg.pose.orientation.w = 1.0
    return msg


def position_of(msg: PoseStamped) -> npt.NDArray[np.float64]:
    """The position of a PoseStamped as an array (3,), metres (not validated)."""
    p = msg.pose.position
    return np.array([p.x, p.y, p.z], dtype=np.float64)


def pose_refusal_reason(msg: PoseStamped, grid: Grid, frame_id: str = MAP_FRAME) -> str | None:
    """Why a goal or setpoint pose must be refused, or None if it is acceptable.

    Refused: a frame other than ``frame_id``, a NaN or infinite position or orientation, and
    a position outside the region of ``grid``. Obstacles and reachability are the concern of
    the node that knows the world (the strategic agent, the simulator).
    """
    if msg.header.frame_id != frame_id:
        return str(ConfigError("header.frame_id", msg.header.frame_id, repr(frame_id)))
    position = position_of(msg)
    o = msg.pose.orientation
    if not np.all(np.isfinite(position)):
        return str(ConfigError("pose.position", position.tolist(), "finite x, y, z (no NaN or inf)"))
    if not all(math.isfinite(v) for v in (o.x, o.y, o.z, o.w)):
        return str(ConfigError("pose.orientation", [o.x, o.y, o.z, o.w], "a finite quaternion"))
    if not grid.contains_position(position):
        c = grid.config
        return str(ConfigError(
            "pose.position", position.tolist(),
            f"inside the region: x in [0, {c.size_x_m}), y in [0, {c.size_y_m}),"
            f" z in [0, {c.max_altitude_m}) m",
        ))
    return None


def encode_odometry(
    stamp: Time,
    position_m: npt.ArrayLike,
    velocity_mps: npt.ArrayLike,
    frame_id: str = MAP_FRAME,
    child_frame_id: str = BASE_FRAME,
) -> Odometry:
    """Odometry of a UAV that keeps its body axes aligned with ``map`` (identity orientation),
    so that the body-frame twist equals the ENU velocity."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose = encode_pose(stamp, position_m, frame_id).pose
    vx, vy, vz = (float(v) for v in np.asarray(velocity_mps, dtype=np.float64))
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = vx, vy, vz
    return msg


# --- status --------------------------------------------------------------------------------

def _status_text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def encode_status(
    stamp: Time,
    name: str,
    values: Mapping[str, Any],
    level: bytes = DiagnosticStatus.OK,
    message: str = "",
    hardware_id: str = "",
) -> DiagnosticArray:
    """A DiagnosticArray with one DiagnosticStatus ``name``; non-string values are JSON."""
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=str(k), value=_status_text(v)) for k, v in values.items()]
    array_msg = DiagnosticArray()
    array_msg.header.stamp = stamp
    array_msg.status = [status]
    return array_msg


def decode_status(msg: DiagnosticArray, name: str | None = None) -> dict[str, str]:
    """The key/value strings of the status named ``name`` (or of the only status)."""
    statuses = [s for s in msg.status if name is None or s.name == name]
    if len(statuses) != 1:
        raise ConfigError("status", [s.name for s in msg.status], f"exactly one status named {name!r}")
    return {kv.key: kv.value for kv in statuses[0].values}
