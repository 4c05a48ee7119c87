"""The autopilot's MAVLink endpoint: commands with COMMAND_ACK, offboard setpoints, parameters, streams.

Two links (offboard API and ground station), one receive thread, one wall-clock heartbeat thread (1 Hz in
every clock mode: MAVSDK drops a link after 3 s of wall time without one), and ``tick(snapshot)`` called by
the sim loop to send the telemetry streams that are due in sim time. Commands act on the autopilot
through a ``Host`` (the process), under its lock, at the sim time the host reports.

PX4's preflight behaviours (sitl/autopilot/health.py, off by default) show here: the onboard link's
heartbeats are watched (wall clock) and its loss announced by STATUSTEXT, a refused command's reason
goes out as STATUSTEXT, SYS_STATUS clears the pre-arm bit while the mission computer is lost, and the
reported altitudes carry the estimator's drift.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import select
import struct
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink2

from msgs.profiling import name_os_thread
from sitl.autopilot import (
    Autopilot,
    FlightMode,
    OffboardSetpoint,
    ParamError,
    ParamType,
    Result,
    SetpointKind,
    VehicleView,
    mode_from_px4,
)
from sitl.autopilot.health import MISSION_COMPUTER_LOST, MISSION_COMPUTER_REGAINED
from sitl.mavlink import telemetry
from sitl.mavlink.transport import MavLink

log = logging.getLogger(__name__)

FORCE_MAGIC = 21196  # ARM_DISARM param2 that forces arm/disarm (PX4/MAVLink convention)
HEARTBEAT_PERIOD_S = 1.0
PROMPT_HEARTBEAT_MIN_GAP_S = 0.2  # a mode change is reported at once, but never faster than this
IGNORE_POS, IGNORE_VEL, IGNORE_ACC, IGNORE_YAW, IGNORE_YAW_RATE = 0x7, 0x38, 0x1C0, 0x400, 0x800
BODY_FRAMES = (mavlink2.MAV_FRAME_BODY_NED, mavlink2.MAV_FRAME_BODY_FRD)
CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
)
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255  # reports itself as PX4 v1.15.0 release


class Host(Protocol):
    """What the endpoint needs from the process (the sim loop owns the vehicle and the autopilot)."""

    lock: threading.RLock
    autopilot: Autopilot

    def view(self) -> VehicleView: ...  # latest vehicle view; called with ``lock`` held

    def on_setpoint(self, sp: OffboardSetpoint) -> None: ...  # called with ``lock`` held


def decode_setpoint(msg: mavlink2.MAVLink_message) -> OffboardSetpoint | None:
    """SET_POSITION_TARGET_LOCAL_NED -> setpoint, or None for combinations not flown here."""
    mask, frame = msg.type_mask, msg.coordinate_frame
    use_pos, use_vel = (mask & IGNORE_POS) != IGNORE_POS, (mask & IGNORE_VEL) != IGNORE_VEL
    yaw = msg.yaw if not mask & IGNORE_YAW else math.nan
    yaw_rate = msg.yaw_rate if not mask & IGNORE_YAW_RATE else math.nan
    if frame == mavlink2.MAV_FRAME_LOCAL_NED and use_pos:
        return OffboardSetpoint(SetpointKind.POS_NED, (msg.x, msg.y, msg.z), yaw, yaw_rate)
    if frame == mavlink2.MAV_FRAME_LOCAL_NED and use_vel:
        return OffboardSetpoint(SetpointKind.VEL_NED, (msg.vx, msg.vy, msg.vz), yaw, yaw_rate)
    if frame in BODY_FRAMES and use_vel and not use_pos:
        return OffboardSetpoint(SetpointKind.VEL_BODY, (msg.vx, msg.vy, msg.vz), yaw, yaw_rate)
    return None


def encode_param_value(value: float, ptype: ParamType) -> float:
    """PX4's bytewise encoding: an INT32 travels as the float with the same bytes."""
    if ptype is ParamType.INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode_param_value(value: float, ptype: int) -> float:
    if ptype == ParamType.INT32:
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(value)


class MavlinkEndpoint:
    def __init__(self, host: Host, links: dict[str, MavLink], rates_hz: dict[str, float], home: telemetry.Home,
                 sysid: int, mav_type: int) -> None:  # fmt: skip
        self.host, self.links, self.home = host, links, home
        self.sysid, self.mav_type = sysid, mav_type
        self.default_rates_hz = dict(rates_hz)
        self.schedules = {name: telemetry.StreamSchedule(rates_hz) for name in links}
        self.stats: Counter[str] = Counter()
        self._mode_armed: tuple[FlightMode, bool] = (host.autopilot.mode, host.autopilot.armed)
        self._sent_mode_armed: tuple[FlightMode, bool] | None = None
        self._last_heartbeat_wall_s = 0.0
        self._hb_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._snapshot: telemetry.Snapshot | None = None
        self._text_id = 0
        self._handlers: dict[str, Callable[[MavLink, mavlink2.MAVLink_message], None]] = {
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_setpoint,
            "PARAM_REQUEST_LIST": self._on_param_list,
            "PARAM_REQUEST_READ": self._on_param_read,
            "PARAM_SET": self._on_param_set,
            "HEARTBEAT": self._on_heartbeat,
            "MISSION_REQUEST_LIST": self._on_mission_request_list,
            "MISSION_CLEAR_ALL": self._on_mission_clear_all,
            "MISSION_COUNT": self._on_mission_count,
        }

    # ---- threads -------------------------------------------------------------------------------
    def start(self) -> None:
        for target, name in ((self._rx_loop, "mavlink-rx"), (self._heartbeat_loop, "mavlink-heartbeat")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        for link in self.links.values():
            link.close()

    def _rx_loop(self) -> None:
        name_os_thread("sitl-mav-rx")
        socks = {link.sock: link for link in self.links.values()}
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select(list(socks), [], [], 0.05)
            except (OSError, ValueError):
                return  # sockets closed on shutdown
            for sock in ready:
                link = socks[sock]
                link.receive(lambda m, link=link: self._dispatch(link, m))

    def _heartbeat_loop(self) -> None:
        """1 Hz on the wall clock; a mode/arming change goes out at once (at most every 0.2 s)."""
        name_os_thread("sitl-mav-hb")
        while not self._stop.wait(0.05):
            gap = time.monotonic() - self._last_heartbeat_wall_s
            changed = self._mode_armed != self._sent_mode_armed
            if gap >= HEARTBEAT_PERIOD_S - 0.025 or (changed and gap >= PROMPT_HEARTBEAT_MIN_GAP_S):
                self.send_heartbeat()
            with self.host.lock:
                lost = self.host.autopilot.health.check_onboard(time.monotonic())
            if lost:
                log.warning("onboard link silent: %s", MISSION_COMPUTER_LOST)
                self.statustext(MISSION_COMPUTER_LOST, mavlink2.MAV_SEVERITY_CRITICAL)

    def send_heartbeat(self) -> None:
        with self._hb_lock:
            mode, armed = self._sent_mode_armed = self._mode_armed
            for link in self.links.values():
                link.send(telemetry.heartbeat(link.mav, self.mav_type, armed, mode))
            self._last_heartbeat_wall_s = time.monotonic()

    def statustext(self, text: str, severity: int = mavlink2.MAV_SEVERITY_CRITICAL) -> None:
        """STATUSTEXT on every link (PX4 tells every link why it refused); a text over 50 bytes goes in
        chunks with one ``id`` (MAVLink 2), the last one shorter than 50 bytes (null-terminated)."""
        raw = text.encode()
        chunks = [raw[i : i + 50] for i in range(0, len(raw) + 1, 50)] if len(raw) > 50 else [raw]
        self._text_id = self._text_id % 65535 + 1 if len(chunks) > 1 else 0
        for link in self.links.values():
            for seq, chunk in enumerate(chunks):
                link.send(link.mav.statustext_encode(severity, chunk, self._text_id, seq))
        self.stats["statustext"] += 1

    # ---- telemetry (sim loop) -----------------------------------------------------------------
    def _build(self, name: str, link: MavLink, snap: telemetry.Snapshot) -> mavlink2.MAVLink_message:
        """A telemetry message as the estimator reports it: altitudes with its drift, health with the
        pre-arm bit cleared for the failures PX4 reports before an arm request."""
        ap = self.host.autopilot
        if name == "SYS_STATUS":
            return telemetry.sys_status(link.mav, prearm_ok=not ap.health.reported_failures())
        bias = ap.health.alt_bias_m
        if not bias:
            return telemetry.build(name, link.mav, snap, self.home)
        if name == "ALTITUDE":  # the barometer (altitude_monotonic) does not drift, the estimate does
            msg = telemetry.build(name, link.mav, snap, self.home)
            msg.altitude_amsl, msg.altitude_local, msg.altitude_relative = (
                msg.altitude_amsl - bias, msg.altitude_local - bias, msg.altitude_relative - bias)  # fmt: skip
            return msg
        snap = dataclasses.replace(snap, pos_ned_m=snap.pos_ned_m + [0.0, 0.0, bias])
        return telemetry.build(name, link.mav, snap, self.home)

    def tick(self, snap: telemetry.Snapshot) -> None:
        """Send what is due at ``snap.t_s``; report a mode/arming change by a prompt heartbeat."""
        self._snapshot = snap
        self._mode_armed = (snap.mode, snap.armed)  # the heartbeat thread reports a change promptly
        for name, link in self.links.items():
            for msg_name in self.schedules[name].due(snap.t_s):
                link.send(self._build(msg_name, link, snap))

    def send_now(
        self,
        snap: telemetry.Snapshot,
        names: tuple[str, ...],
        heartbeat: bool = False,
        links: tuple[str, ...] | None = None,
    ) -> None:
        """Send ``names`` for ``snap`` now on ``links`` (default: every link; lockstep: the pose a frame was
        rendered from, for the offboard link), after a heartbeat on every link with the mode and arming at
        ``snap`` if ``heartbeat``."""
        self._snapshot = snap
        if heartbeat:
            self._mode_armed = (snap.mode, snap.armed)
            self.send_heartbeat()
        for name, link in self.links.items():
            if links is not None and name not in links:
                continue
            for msg_name in names:
                link.send(self._build(msg_name, link, snap))

    def rewind(self) -> None:
        for s in self.schedules.values():
            s.rewind()

    # ---- dispatch -----------------------------------------------------------------------------
    def _dispatch(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            self.stats["ignored"] += 1
            return
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.sysid):
            self.stats["wrong_sysid"] += 1
            return
        try:
            handler(link, msg)
        except Exception:  # a handler bug must never take the link down; it is logged with its message
            self.stats["handler_errors"] += 1
            log.exception("error handling %s on %s link", msg.get_type(), link.name)

    def _ack(self, link: MavLink, msg: mavlink2.MAVLink_message, command: int, result: Result) -> None:
        hdr = msg.get_header()
        link.send(link.mav.command_ack_encode(command, int(result), 0, 0, hdr.srcSystem, hdr.srcComponent))
        self.stats[f"ack_{result.name.lower()}"] += 1

    def _on_command_long(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._answer(link, msg, params)

    def _on_command_int(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        self._answer(
            link, msg, (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        )

    def _answer(self, link: MavLink, msg: mavlink2.MAVLink_message, params: tuple[float, ...]) -> None:
        """ACK first, then any requested message (as PX4 does: clients wait for the ACK)."""
        C = mavlink2
        requested = {C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: C.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                     C.MAV_CMD_GET_HOME_POSITION: C.MAVLINK_MSG_ID_HOME_POSITION}.get(msg.command)  # fmt: skip
        if msg.command == C.MAV_CMD_REQUEST_MESSAGE:
            requested = int(params[0]) if math.isfinite(params[0]) else -1
        if requested is None:
            self._ack(link, msg, msg.command, self._command(link, msg.command, params))
            return
        send = self._requested(link, requested)
        self._ack(link, msg, msg.command, Result.ACCEPTED if send is not None else Result.DENIED)
        if send is not None:
            link.send(send)

    def _command(self, link: MavLink, command: int, p: tuple[float, ...]) -> Result:
        C = mavlink2
        if command == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(link, p[0], p[1])
        with self.host.lock:
            ap, view = self.host.autopilot, self.host.view()
            if command == C.MAV_CMD_COMPONENT_ARM_DISARM:
                force = int(p[1]) == FORCE_MAGIC if math.isfinite(p[1]) else False
                result, why = ap.arm(view, force) if p[0] == 1 else ap.disarm(view, force)
            elif command == C.MAV_CMD_DO_SET_MODE:
                result, why = self._set_mode(ap, view, p)
            elif command == C.MAV_CMD_NAV_TAKEOFF:
                alt = (
                    p[6] - self.home.alt_amsl_m
                    if math.isfinite(p[6]) and p[6] > self.home.alt_amsl_m
                    else None
                )
                result, why = ap.takeoff(view, alt)
            elif command == C.MAV_CMD_NAV_LAND:
                result, why = ap.land(view)
            elif command == C.MAV_CMD_NAV_LOITER_UNLIM:
                result, why = ap.set_mode(FlightMode.HOLD, view)
            else:
                result, why = Result.UNSUPPORTED, "command not supported"
            self._mode_armed = (ap.mode, ap.armed)
        log.info("command %d on %s link: %s (%s)", command, link.name, result.name, why)
        if result is not Result.ACCEPTED and command != C.MAV_CMD_SET_MESSAGE_INTERVAL:
            self.statustext(why)
        return result

    def _on_heartbeat(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        """The onboard link's heartbeats tell the autopilot its mission computer is there."""
        if link.name != "offboard" or msg.type != mavlink2.MAV_TYPE_ONBOARD_CONTROLLER:
            return  # PX4 counts the heartbeats of an onboard controller (MAVSDK as a companion computer)
        with self.host.lock:
            back = self.host.autopilot.health.on_onboard_heartbeat(time.monotonic())
        if back:
            self.statustext(MISSION_COMPUTER_REGAINED, mavlink2.MAV_SEVERITY_INFO)

    @staticmethod
    def _set_mode(ap: Autopilot, view: VehicleView, p: tuple[float, ...]) -> tuple[Result, str]:
        if (
            not all(math.isfinite(x) for x in p[:3])
            or not int(p[0]) & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        ):
            return Result.DENIED, "only custom (PX4) modes are supported"
        mode = mode_from_px4(int(p[1]), int(p[2]))
        if mode is None:
            return Result.DENIED, f"mode main={int(p[1])} sub={int(p[2])} not available"
        return ap.set_mode(mode, view)

    def _requested(self, link: MavLink, msg_id: int) -> mavlink2.MAVLink_message | None:
        """The message a REQUEST_MESSAGE asks for, or None when it cannot be given."""
        if msg_id == mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return link.mav.autopilot_version_encode(
                CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x26AC, 0x11, 1000 + self.sysid)  # fmt: skip
        name = telemetry.STREAM_IDS.get(msg_id)
        snap = self._snapshot
        if name == "HOME_POSITION":
            return telemetry.home_position(link.mav, self.home, snap.t_s if snap else 0.0)
        if name is None or snap is None:
            return None
        return self._build(name, link, snap)

    def _set_interval(self, link: MavLink, msg_id: float, interval_us: float) -> Result:
        name = telemetry.STREAM_IDS.get(int(msg_id)) if math.isfinite(msg_id) else None
        if name is None or not math.isfinite(interval_us):
            return Result.DENIED
        if interval_us == 0:
            rate = self.default_rates_hz.get(name, 0.0)
            interval_s = 1.0 / rate if rate > 0 else -1.0
        else:
            interval_s = -1.0 if interval_us < 0 else max(interval_us * 1e-6, 0.001)
        self.schedules[link.name].set_interval(name, interval_s)
        return Result.ACCEPTED

    def _on_setpoint(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        sp = decode_setpoint(msg)
        if sp is None:
            self.stats["setpoints_unsupported"] += 1
            return
        with self.host.lock:
            self.host.on_setpoint(sp)

    # ---- parameters ----------------------------------------------------------------------------
    def _param_value(self, link: MavLink, name: str) -> None:
        store = self.host.autopilot.params
        spec = store.spec(name)
        link.send(link.mav.param_value_encode(
            name.encode(), encode_param_value(store[name], spec.type), int(spec.type), len(store.names()), store.index(name)))  # fmt: skip

    def _on_param_list(self, link: MavLink, _msg: mavlink2.MAVLink_message) -> None:
        for name in self.host.autopilot.params.names():
            self._param_value(link, name)

    def _on_param_read(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        names = self.host.autopilot.params.names()
        pid = msg.param_id.decode(errors="replace") if isinstance(msg.param_id, bytes) else str(msg.param_id)
        if msg.param_index >= 0:
            name = names[msg.param_index] if msg.param_index < len(names) else None
        else:
            name = pid if pid in names else None
        if name is None:
            self.stats["param_unknown"] += 1
            return
        self._param_value(link, name)

    def _on_param_set(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        pid = msg.param_id.decode(errors="replace") if isinstance(msg.param_id, bytes) else str(msg.param_id)
        store = self.host.autopilot.params
        if pid not in store.names():
            self.stats["param_unknown"] += 1
            log.warning("PARAM_SET of unknown parameter %r refused", pid)
            return
        try:
            with self.host.lock:
                store.set(pid, decode_param_value(msg.param_value, msg.param_type))
            log.info("parameter %s set to %s", pid, store[pid])
        except ParamError as exc:
            self.stats["param_refused"] += 1
            log.warning("PARAM_SET refused: %s", exc)
        self._param_value(link, pid)  # the current value, changed or not, answers the set

    # ---- mission protocol (ground stations ask at connect) -------------------------------------
    def _on_mission_request_list(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        """No mission, fence or rally points are stored: each list has zero items, as on a fresh PX4."""
        hdr = msg.get_header()
        link.send(link.mav.mission_count_encode(hdr.srcSystem, hdr.srcComponent, 0, msg.mission_type))

    def _on_mission_clear_all(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        self._mission_ack(link, msg, mavlink2.MAV_MISSION_ACCEPTED)

    def _on_mission_count(self, link: MavLink, msg: mavlink2.MAVLink_message) -> None:
        """An upload is refused: the SITL flies take-off, hold, land and offboard, not missions."""
        self.stats["mission_upload_refused"] += 1
        self._mission_ack(link, msg, mavlink2.MAV_MISSION_UNSUPPORTED)

    @staticmethod
    def _mission_ack(link: MavLink, msg: mavlink2.MAVLink_message, result: int) -> None:
        hdr = msg.get_header()
        link.send(link.mav.mission_ack_encode(hdr.srcSystem, hdr.srcComponent, result, msg.mission_type))
