"""One SITL + companion pair on its own instance: ports, processes, the GCS link and the Zenoh link.

Every pair gets fresh free ports (never the fixed defaults), so pairs and test runs can share a
machine. Start order: the GCS listener first (so no telemetry is lost), the SITL, and at once the
companion (it imports torch and MAVSDK while the SITL compiles; Zenoh and MAVSDK wait for the SITL's
ports by themselves); then the SITL's ``SITL READY``, the Zenoh link, and the companion's status in a
phase in which it accepts ``land``. The SITL is spawned hovering at a staging point; each trial resets it.
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from groundstation.campaign.config import REPO_ROOT, CampaignConfig
from groundstation.campaign.vehicle_link import VehicleLink
from groundstation.procs import Child, ChildError, free_ports
from groundstation.tlog import GcsLink
from msgs import ClockMode, Keys, instance_ports
from msgs.config import ConfigError, read_yaml

log = logging.getLogger(__name__)

SITL_READY_LINE = "SITL READY"


def derived_config(base: str | None, default: Path, overrides: dict[str, Any], out: Path) -> str | None:
    """Write ``base`` (or ``default``) with dotted ``overrides`` merged in to ``out``; its path, or
    ``base`` unchanged when there is nothing to override. The child validates the result."""
    if not overrides:
        return base
    src = Path(base) if base else default
    data = read_yaml(src) if src.is_file() else {}
    for dotted, value in overrides.items():
        node = data
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{src}: cannot override {dotted!r}: {key!r} is not a section")
        node[leaf] = value
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"# derived from {src} by the ground station: {overrides}\n" + yaml.safe_dump(data))
    return str(out)


class Pair:
    def __init__(self, cfg: CampaignConfig, worker: int, out_dir: Path, model: str):
        self.cfg = cfg
        self.worker = worker
        self.instance = cfg.first_instance + worker
        self.keys = Keys.for_vehicle(instance_ports(self.instance).sysid)
        self.out_dir = out_dir
        self.model = model
        self.sitl: Child | None = None
        self.companion: Child | None = None
        self.gcs: GcsLink | None = None
        self.link: VehicleLink | None = None
        self.starts = 0
        self.companion_starts = 0
        self.start_failures = 0  # child start-ups that failed and were retried
        self.startups: list[dict[str, Any]] = []  # one per start: worker, wall seconds until ready
        self.offboard_port = self.zenoh_port = 0

    # --- start -----------------------------------------------------------------------------------
    def start(self, with_companion: bool = True) -> None:
        """Start the SITL (and the companion); ChildError, after stopping what did start, if a child
        is not ready."""
        self.stop()
        self.starts += 1
        wall0 = time.monotonic()
        try:
            self._spawn_sitl()
            if with_companion:  # it imports torch and MAVSDK while the SITL compiles; it waits for the links
                self.launch_companion()
            self._wait_sitl()
            if with_companion:
                assert self.companion is not None
                self.companion.wait_ready(self.companion_ready, self.cfg.trial.ready_timeout_s)
            self.startups.append({"worker": self.worker, "wall_s": time.monotonic() - wall0})
        except OSError as exc:
            # a socket of ours that could not bind: a start failure, retried with new ports
            self.stop()
            raise ChildError(f"worker {self.worker}: {type(exc).__name__}: {exc}") from exc
        except BaseException:
            self.stop()
            raise

    def _log_path(self, name: str) -> Path:
        return self.out_dir / "logs" / f"worker{self.worker}_{name}.log"

    def _spawn_sitl(self) -> None:
        """Ports, the GCS listener and the SITL process (not waited for: see ``_wait_sitl``)."""
        cfg, pc = self.cfg, self.cfg.processes
        self.offboard_port, self.zenoh_port = free_ports(2)
        self.gcs = GcsLink(0)  # bound here, before the SITL is told the port
        gcs_port = self.gcs.port
        n, e, d = pc.staging_ned_m
        argv = [
            sys.executable,
            "-m",
            "sitl",
            "--instance",
            str(self.instance),
            "--clock",
            cfg.clock.value,
            "--offboard-port",
            str(self.offboard_port),
            "--gcs-port",
            str(gcs_port),
            "--zenoh-port",
            str(self.zenoh_port),
            "--condition",
            cfg.condition,
            "--seed",
            str(cfg.seed),
            "--start-ned",
            repr(n),
            repr(e),
            repr(d),
            "--yaw-deg",
            repr(cfg.start.yaw_deg),
        ]
        sitl_cfg = derived_config(
            pc.sitl_config,
            REPO_ROOT / "configs" / "sitl.yaml",
            self._sitl_overrides(),
            self.out_dir / "configs" / f"worker{self.worker}_sitl.yaml",
        )
        if sitl_cfg:
            argv += ["--config", sitl_cfg]
        argv += ["--stats-out", str(self._log_path("sitl_stats").with_suffix(".json"))]
        if pc.no_camera:
            argv.append("--no-camera")
        argv += list(pc.extra_sitl_args)
        self.sitl = Child(f"sitl{self.worker}", argv, self._log_path("sitl"))

    def _wait_sitl(self) -> None:
        """Until the SITL prints READY, then open the ground station's Zenoh link to it."""
        assert self.sitl is not None
        self.sitl.wait_ready(SITL_READY_LINE, self.cfg.trial.ready_timeout_s)
        self.link = VehicleLink(
            self.keys, f"tcp/127.0.0.1:{self.zenoh_port}", self.cfg.trial.control_timeout_s
        )

    def stop_companion(self) -> None:
        """Between trials: the companion gets ``companion_stop_grace_s`` to exit, then SIGKILL."""
        if self.companion is not None:
            self.companion.stop(self.cfg.processes.companion_stop_grace_s)
            self.companion = None

    def start_companion(self) -> None:
        """(Re)start the companion alone and wait until it accepts ``land``."""
        self.launch_companion()
        assert self.companion is not None
        self.companion.wait_ready(self.companion_ready, self.cfg.trial.ready_timeout_s)

    def launch_companion(self) -> None:
        """(Re)start the companion process without waiting for it."""
        pc = self.cfg.processes
        self.stop_companion()
        if self.link is not None:
            self.link.clear_status()  # the old companion's last status must not count as ready
        self.companion_starts += 1
        argv = [
            sys.executable,
            "-m",
            "companion",
            "--instance",
            str(self.instance),
            "--mavlink",
            f"udpin://127.0.0.1:{self.offboard_port}",
            "--zenoh-connect",
            f"tcp/127.0.0.1:{self.zenoh_port}",
            "--model",
            self.model,
            "--stats-json",
            str(self._log_path(self._companion_stats_name()).with_suffix(".json")),
        ]
        comp_cfg = derived_config(
            pc.companion_config,
            REPO_ROOT / "configs" / "companion.yaml",
            self._lockstep(pc.lockstep_companion_overrides),
            self.out_dir / "configs" / f"worker{self.worker}_companion.yaml",
        )
        if comp_cfg:
            argv += ["--config", comp_cfg]
        argv += list(pc.extra_companion_args)
        self.companion = Child(f"companion{self.worker}", argv, self._log_path("companion"))

    def _companion_stats_name(self) -> str:
        """One stats file per companion process: workerN_companion_stats.json for the first, then
        workerN_companion2_stats.json, ... (a restart, e.g. for the confidence probe, keeps the first's)."""
        n = self.companion_starts
        return "companion_stats" if n <= 1 else f"companion{n}_stats"

    def _sitl_overrides(self) -> dict[str, Any]:
        """The SITL's lockstep overrides, plus a derived camera config when the camera has some."""
        pc = self.cfg.processes
        over = dict(self._lockstep(pc.lockstep_sitl_overrides))
        cam_over = self._lockstep(pc.lockstep_camera_overrides)
        if cam_over:
            base_sitl = Path(pc.sitl_config) if pc.sitl_config else REPO_ROOT / "configs" / "sitl.yaml"
            base_cam = over.get("camera_config") or (read_yaml(base_sitl) if base_sitl.is_file() else {}).get(
                "camera_config"
            )
            over["camera_config"] = derived_config(
                base_cam,
                REPO_ROOT / "configs" / "camera.yaml",
                cam_over,
                self.out_dir / "configs" / f"worker{self.worker}_camera.yaml",
            )
        return over

    def _lockstep(self, overrides: dict[str, Any]) -> dict[str, Any]:
        return overrides if self.cfg.clock is ClockMode.LOCKSTEP else {}

    def companion_up(self) -> bool:
        """The companion publishes status (it has imported its modules and opened its links)."""
        return self.link is not None and self.link.status is not None

    def companion_ready(self) -> bool:
        st = self.link.status if self.link else None
        return st is not None and st.phase.value in self.cfg.trial.companion_ready_phases

    # --- health ------------------------------------------------------------------------------------
    def dead_child(self) -> str | None:
        """Why a child is gone, or None while both run."""
        if self.sitl is None:
            return "SITL not started"
        if self.companion is None:
            return "companion not started"
        for child in (self.sitl, self.companion):
            if not child.alive():
                return child.exit_reason()
        return None

    def wait_companion_ready(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not self.companion_ready():
            dead = self.dead_child()
            if dead:
                raise ChildError(dead)
            if time.monotonic() > deadline:
                st = self.link.status if self.link else None
                phase = st.phase.value if st else "no status"
                raise ChildError(f"companion not ready for 'land' after {timeout_s:.0f} s (phase: {phase})")
            time.sleep(0.02)

    # --- stop ----------------------------------------------------------------------------------------
    def kill(self) -> None:
        """Kill both children at once (Ctrl-C path; safe from any thread)."""
        for child in (self.companion, self.sitl):
            if child is not None:
                child.kill()

    def stop(self) -> None:
        grace = self.cfg.processes.stop_timeout_s
        self.stop_companion()
        if self.link is not None:
            self.link.close()
            self.link = None
        if self.sitl is not None:
            self.sitl.stop(grace)
            self.sitl = None
        if self.gcs is not None:
            self.gcs.close()
            self.gcs = None
