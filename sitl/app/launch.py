"""Builds the process from its config: links first (so a busy port fails fast), then Zenoh, the vehicle
(gain design/JIT), the camera, and a warm-up step so the first tick does not stall on compilation."""

from __future__ import annotations

import logging

from msgs.keys import InstancePorts, Keys
from msgs.zenoh_session import ZenohError
from sitl.app.config import SitlConfig
from sitl.app.zenoh_io import SitlZenoh
from sitl.mavlink.endpoint import MavlinkEndpoint
from sitl.mavlink.telemetry import Home
from sitl.mavlink.transport import LinkError, MavLink, read_signing_key

log = logging.getLogger(__name__)


class LaunchError(RuntimeError):
    """The process cannot start (port in use, missing module or file); one line for the user."""


def _links(cfg: SitlConfig, ports: InstancePorts) -> dict[str, MavLink]:
    m = cfg.mavlink
    key = read_signing_key(m.gcs_signing_key_file) if m.gcs_signing_key_file else None
    off = MavLink("offboard", ports.sysid, 1, (m.bind_host, m.local_offboard_port),
                  (m.peer_host, m.offboard_port or ports.mavlink_offboard_port))  # fmt: skip
    try:
        gcs = MavLink("gcs", ports.sysid, 1, (m.bind_host, m.local_gcs_port),
                      (m.peer_host, m.gcs_port or ports.mavlink_gcs_port), signing_key=key)  # fmt: skip
    except LinkError:
        off.close()
        raise
    return {"offboard": off, "gcs": gcs}


def _camera(cfg: SitlConfig):
    from sitl.app.render_process import RenderProcess, RenderSpec

    spec = RenderSpec(cfg.camera_config, cfg.world_config, cfg.scenario.condition, cfg.scenario.seed)
    return RenderProcess(spec)


def _pad_ned(cfg: SitlConfig) -> tuple[float, float, float]:
    try:
        from sitl.world.config import load_world_config
    except ImportError:
        return (0.0, 0.0, 0.0)
    pad = load_world_config(cfg.world_config).pad
    return (pad.north_m, pad.east_m, 0.0)


def build(cfg: SitlConfig, ports: InstancePorts, keys: Keys):
    """(SitlProcess, MavlinkEndpoint). The vehicle (JAX) is imported only once the ports are ours."""
    try:
        links = _links(cfg, ports)
    except LinkError as exc:
        raise LaunchError(str(exc)) from None
    zenoh_port = cfg.zenoh.port or ports.zenoh_port
    proc = zen = camera = None
    try:
        listen = f"tcp/{cfg.zenoh.listen_host}:{zenoh_port}"
        zen = SitlZenoh(
            keys, listen, list(cfg.zenoh.connect), on_ack=lambda a: proc.gate.push_ack(a) if proc else None
        )
        from sitl.app.runner import SitlProcess
        from sitl.vehicle import VehicleSim

        camera = _camera(cfg) if cfg.scenario.camera else None  # the child builds its world meanwhile
        vehicle = VehicleSim(cfg.vehicle_config)
        if camera is not None:
            try:
                camera.wait_ready()
            except (ValueError, RuntimeError) as exc:
                raise LaunchError(f"camera: {exc}") from None
        pad = camera.pad_ned_m if camera is not None else _pad_ned(cfg)
        proc = SitlProcess(cfg, vehicle, camera, zen, pad)
        zen.on_control = proc.gate.control_arrived
    except BaseException as exc:
        for link in links.values():
            link.close()
        if zen is not None:
            zen.close()  # an open Zenoh session would keep the process alive
        if camera is not None:
            camera.close()
        if isinstance(exc, ZenohError | ValueError):
            raise LaunchError(str(exc)) from None
        raise
    home = Home(cfg.home.lat_deg, cfg.home.lon_deg, cfg.home.alt_amsl_m)
    endpoint = MavlinkEndpoint(
        proc, links, cfg.mavlink.rates_hz.model_dump(), home, ports.sysid, cfg.mavlink.mav_type
    )
    proc.endpoint = endpoint
    proc.warm_up()
    log.info("MAVLink offboard -> %s:%d, gcs -> %s:%d; Zenoh %s; keys %s; clock %s",
             cfg.mavlink.peer_host, links["offboard"].peer[1], cfg.mavlink.peer_host, links["gcs"].peer[1],
             f"tcp/{cfg.zenoh.listen_host}:{zenoh_port}", keys.prefix, cfg.clock.mode.value)  # fmt: skip
    return proc, endpoint
