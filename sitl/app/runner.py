"""The SITL process loop: physics, autopilot, telemetry, truth, camera and sim control on one clock.

One loop thread owns the vehicle state. Each tick: the autopilot turns the latest view into a control
target, the vehicle advances ``physics_steps_per_tick`` 200 Hz steps, telemetry that is due goes out,
truth at ``truth_rate_hz``. Time is an integer step count (t = steps * dt), monotonic across resets, so
MAVLink timestamps never go back. ``realtime`` sleeps to the wall clock; ``lockstep`` runs flat out and,
with the camera on, holds at each frame until the companion's FrameAck (msgs/lockstep.py).
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np

from msgs.lockstep import ClockMode
from msgs.profiling import StageClock
from msgs.sim import SimControlReply, SimControlRequest, SimOp, SimTruth
from sitl.app.camera_worker import CameraWorker, FrameJob
from sitl.app.config import SitlConfig
from sitl.app.lockstep import LockstepGate
from sitl.app.vehicle_io import to_reference, to_snapshot, to_view
from sitl.app.zenoh_io import SitlZenoh
from sitl.autopilot import Autopilot, FlightMode, OffboardSetpoint, ParamStore
from sitl.mavlink.endpoint import MavlinkEndpoint

log = logging.getLogger(__name__)

# Sent just before each lockstep frame, after a heartbeat (mode and arming at t_k), with
# ATTITUDE_QUATERNION last: a companion that waits for the attitude stamped at the frame's stamp
# (companion/autopilot_link.py pose_at) has then had all the others too (one UDP socket, handled in order),
# so no frame is steered on the previous frame's range, position or mode.
FRAME_TELEMETRY = (
    "LOCAL_POSITION_NED",
    "GLOBAL_POSITION_INT",
    "DISTANCE_SENSOR",
    "EXTENDED_SYS_STATE",
    "ATTITUDE",
    "ATTITUDE_QUATERNION",
)
MAX_LAG_S = 0.25  # realtime: further behind the wall clock than this, re-anchor instead of racing


class SitlProcess:
    def __init__(
        self, cfg: SitlConfig, vehicle, camera, zenoh: SitlZenoh, pad_ned_m: tuple[float, float, float]
    ) -> None:
        self.cfg, self.vehicle, self.zenoh = cfg, vehicle, zenoh
        self.clock = cfg.clock.mode
        self.pad_ned_m = np.array(pad_ned_m, dtype=float)
        self.lock = threading.RLock()
        self.autopilot = Autopilot(ParamStore(cfg.params))
        self.gate = LockstepGate(zenoh.control_pending)
        self.endpoint: MavlinkEndpoint | None = None
        self.camera = CameraWorker(camera, zenoh.publish_frame) if camera is not None else None
        self.camera_on = cfg.scenario.camera and camera is not None
        self.condition, self.seed = cfg.scenario.condition, cfg.scenario.seed
        self.n_per_tick = cfg.clock.physics_steps_per_tick
        dt = vehicle.dt_s
        self.steps_per_truth = max(1, round(1.0 / (cfg.truth_rate_hz * dt)))
        self.steps_per_frame = max(1, round(1.0 / (camera.rate_hz * dt))) if camera is not None else 0
        for what, every in (("truth", self.steps_per_truth), ("camera frame", self.steps_per_frame)):
            if every and every % self.n_per_tick:
                raise ValueError(
                    f"clock.physics_steps_per_tick={self.n_per_tick} must divide the {what} period ({every} steps)"
                )
        self.steps = 0
        self.frame_seq = 0
        self._last_frame_step = -1
        self.paused = False
        self._step_budget = 0
        self._step_query = None
        self.tick_periods_s: deque[float] = deque(maxlen=200_000)
        self.stages = StageClock()  # CPU of the loop thread per stage (benchmarks/campaign.py)
        self.overruns = 0
        self.state = None
        self.obs = None
        self.startup_cpu_s: float | None = None  # process CPU when READY (set by __main__)
        self._view = None
        start = cfg.scenario.start_ned_m
        self._spawn(
            None if start is None else np.array(start, float), math.radians(cfg.scenario.yaw_deg), self.seed
        )

    # ---- Host protocol (MAVLink thread, lock held) --------------------------------------------
    @property
    def t_s(self) -> float:
        return self.steps * self.vehicle.dt_s

    def view(self):
        return self._view

    def on_setpoint(self, sp: OffboardSetpoint) -> None:
        handshake = self.clock is ClockMode.LOCKSTEP and self.camera_on
        if handshake:
            self.gate.push_setpoint(sp)
        if not handshake or self.autopilot.mode is not FlightMode.OFFBOARD:
            self.autopilot.offboard_setpoint(sp, self.t_s)

    # ---- scenario ------------------------------------------------------------------------------
    def _spawn(self, start_rel_ned_m: np.ndarray | None, yaw_rad: float, seed: int) -> None:
        """Hover at pad + start (armed, Hold), or disarmed on the pad when start is None."""
        # The camera's frame grid and scene clock restart here (see FrameJob.scene_t_s), so a trial's
        # frames are the same whatever sim time the reset came at.
        self._spawn_step = self.steps
        self._last_frame_step = -1  # frame 0 of the new scene is due now, even if one went out at this step
        if start_rel_ned_m is None:
            state = self.vehicle.ground_state(self.pad_ned_m, yaw_rad, seed)
        else:
            state = self.vehicle.hover_state(self.pad_ned_m + start_rel_ned_m, yaw_rad, seed)
        obs = self.vehicle.observe(state)
        with self.lock:
            self.state, self.obs = state, obs
            self._view = to_view(obs, self.t_s)
            if start_rel_ned_m is None:
                self.autopilot.reset_ground(self._view)
            else:
                self.autopilot.reset_hover(self._view)

    def _reset(self, req: SimControlRequest) -> SimControlReply:
        start = req.start_ned_m if req.start_ned_m is not None else self.cfg.scenario.start_ned_m
        if start is not None and not (start[2] <= -2.0 and max(abs(start[0]), abs(start[1])) <= 5000.0):
            return SimControlReply(False, f"start_ned_m {list(start)}: need D <= -2 m and |N|,|E| <= 5000 m")
        if req.seed is not None:
            self.seed = req.seed
        if req.condition is not None and self.camera is not None:
            try:
                self.camera.set_condition(req.condition, self.seed)
            except (ValueError, KeyError, FileNotFoundError) as exc:
                return SimControlReply(False, f"condition {req.condition!r}: {exc}")
            self.condition = req.condition
        elif self.camera is not None and req.seed is not None:
            self.camera.set_condition(self.condition, self.seed)
        yaw = math.radians(req.yaw_deg if req.yaw_deg is not None else self.cfg.scenario.yaw_deg)
        self._spawn(None if start is None else np.array(start, float), yaw, self.seed)
        if self.endpoint is not None:
            self.endpoint.tick(to_snapshot(self.obs, self.t_s, self.autopilot))
        self._publish_truth()
        log.info(
            "reset to %s (condition %s, seed %d) at t=%.2f s", start, self.condition, self.seed, self.t_s
        )
        return SimControlReply(
            True, data={"t_s": self.t_s, "pos_ned_m": [float(x) for x in self.obs.pos_ned_m]}
        )

    def _control(self) -> None:
        polled = self.zenoh.poll_control()
        while polled is not None:
            query, req, err = polled
            if req is None:
                self.zenoh.reply(query, SimControlReply(False, err))
            elif req.op is SimOp.STEP:
                if not self.paused or req.duration_s is None or not 0 < req.duration_s <= 3600:
                    self.zenoh.reply(
                        query, SimControlReply(False, "step needs pause first and 0 < duration_s <= 3600")
                    )
                else:
                    self._step_budget = max(1, round(req.duration_s / self.vehicle.dt_s))
                    self._step_query = query
            else:
                self.zenoh.reply(query, self._simple_op(req))
            polled = self.zenoh.poll_control()

    def _simple_op(self, req: SimControlRequest) -> SimControlReply:
        if req.op is SimOp.RESET:
            return self._reset(req)
        if req.op in (SimOp.PAUSE, SimOp.RESUME):
            self.paused = req.op is SimOp.PAUSE
            return SimControlReply(True, data={"t_s": self.t_s, "paused": self.paused})
        if req.enabled is None:
            return SimControlReply(False, "camera needs 'enabled': true|false")
        if req.enabled and self.camera is None:
            return SimControlReply(False, "camera not available (started with --no-camera)")
        self.camera_on = req.enabled
        return SimControlReply(True, data={"camera": self.camera_on})

    # ---- the loop ------------------------------------------------------------------------------
    def _tick(self) -> None:
        clock = time.thread_time_ns
        t0 = clock()
        with self.lock:
            target = self.autopilot.step(self._view)
        ref = to_reference(target)
        t1 = clock()
        self.state, self.obs = self.vehicle.advance_observe(self.state, ref, self.n_per_tick)
        t2 = clock()
        with self.lock:
            self.steps += self.n_per_tick
            self._view = to_view(self.obs, self.t_s)
            snap = to_snapshot(self.obs, self.t_s, self.autopilot)
        t3 = clock()
        if self.endpoint is not None and not (self.clock is ClockMode.LOCKSTEP and self._frame_due()):
            # at a lockstep frame's step its FRAME_TELEMETRY goes instead and the periodic streams wait a
            # tick, so no attitude stamped t_k can arrive before that frame's range and position
            self.endpoint.tick(snap)
        t4 = clock()
        st = self.stages
        st.add("autopilot", t1 - t0 + t3 - t2)
        st.add("physics", t2 - t1)
        st.add("telemetry", t4 - t3)
        if self.steps % self.steps_per_truth == 0:
            with st.stage("truth"):
                self._publish_truth()

    def _frame_due(self) -> bool:
        """A camera frame falls on this step (the frame grid restarts at every reset)."""
        return self.camera_on and (self.steps - self._spawn_step) % self.steps_per_frame == 0

    def _frame(self, handshake: bool = True) -> bool:
        """Camera frame k at t_k. Lockstep: telemetry for t_k first, then the frame, then the handshake.

        ``handshake=False`` publishes without waiting for an ack (the first frame, before READY).
        False when a sim-control request released the held frame: serve it before stepping on."""
        self._last_frame_step = self.steps
        lockstep = self.clock is ClockMode.LOCKSTEP
        job = FrameJob(
            self.frame_seq,
            self.t_s,
            (self.steps - self._spawn_step) * self.vehicle.dt_s,  # from whole steps: alike at any sim time
            self.obs.pos_ned_m,
            self.obs.quat_wxyz,
            self.obs.vel_ned_m_s,
            self.obs.omega_body_rad_s,
        )
        if lockstep and self.endpoint is not None:
            snap = to_snapshot(self.obs, self.t_s, self.autopilot)
            # to the companion's link only: the ground station's gets its configured streams
            self.endpoint.send_now(snap, FRAME_TELEMETRY, heartbeat=True, links=("offboard",))
        if not self.camera.submit(job, wait=lockstep or not handshake):  # the first frame: wait for it
            return True
        self.frame_seq += 1
        if lockstep and handshake:
            result = self.gate.wait(job.seq, self.cfg.clock.ack_timeout_s)
            if result.released:
                return False
            if result.setpoint is not None and (result.ack is None or result.ack.setpoint_seq is not None):
                with self.lock:
                    self.autopilot.offboard_setpoint(result.setpoint, self.t_s)
        return True

    def _publish_truth(self) -> None:
        o, ap = self.obs, self.autopilot
        info = self.camera.latest if self.camera is not None else None
        truth = SimTruth(
            t_s=self.t_s,
            pos_ned_m=tuple(float(x) for x in o.pos_ned_m),
            vel_ned_m_s=tuple(float(x) for x in o.vel_ned_m_s),
            quat_wxyz=tuple(float(x) for x in o.quat_wxyz),
            landed=ap.landed,
            armed=ap.armed,
            mode=ap.mode.label,
            pad_ned_m=tuple(float(x) for x in self.pad_ned_m),
            pad_box_px=None if info is None else info.pad_box_px,
            frame_seq=None if info is None else info.seq,
            condition=self.condition,
        )
        self.zenoh.publish_truth(truth.encode())

    def run(self, stop: threading.Event) -> None:
        period_s = self.n_per_tick * self.vehicle.dt_s
        realtime = self.clock is ClockMode.REALTIME
        next_wall = time.perf_counter()
        last_wall, last_stats = next_wall, time.monotonic()
        while not stop.is_set():
            with self.stages.stage("sim_control"):
                self._control()
            if self.paused and self._step_budget <= 0:
                time.sleep(0.005)
                next_wall = time.perf_counter()
                continue
            if self._frame_due() and self._last_frame_step != self.steps:
                with self.stages.stage("frame"):
                    held = self._frame()
                if not held:
                    continue  # a control request let the held frame go: serve it before this step
            self._tick()
            self._after_step_budget()
            if time.monotonic() - last_stats >= self.cfg.stats_log_period_s:
                self.log_stats()
                last_stats = time.monotonic()
            now = time.perf_counter()
            self.tick_periods_s.append(now - last_wall)
            last_wall = now
            if realtime and not self.paused:
                next_wall += period_s
                if next_wall - now < -MAX_LAG_S:
                    self.overruns += 1
                    next_wall = now
                elif next_wall > now:
                    time.sleep(next_wall - now)

    def _after_step_budget(self) -> None:
        if self._step_budget <= 0:
            return
        self._step_budget -= self.n_per_tick
        if self._step_budget <= 0 and self._step_query is not None:
            self.zenoh.reply(self._step_query, SimControlReply(True, data={"t_s": self.t_s}))
            self._step_query = None

    def warm_up(self) -> None:
        """Compile advance/observe now (a throw-away step), so the first real tick keeps its period."""
        from sitl.vehicle import Reference

        self.vehicle.advance_observe(self.state, Reference.off(), self.n_per_tick)
        self.vehicle.observe(self.state)

    # ---- reporting -----------------------------------------------------------------------------
    def stats(self) -> dict:
        p = np.array(self.tick_periods_s) if self.tick_periods_s else np.zeros(1)
        ep = self.endpoint
        return {
            "t_s": self.t_s,
            "tick_period_ms": {
                "p50": float(np.percentile(p, 50) * 1e3),
                "p99": float(np.percentile(p, 99) * 1e3),
                "max": float(p.max() * 1e3),
                "n": len(self.tick_periods_s),
            },  # fmt: skip
            "overruns": self.overruns,
            "links": {n: {"sent": dict(link.sent), "rx": dict(link.stats)} for n, link in ep.links.items()}
            if ep
            else {},
            "endpoint": dict(ep.stats) if ep else {},
            "autopilot": dict(self.autopilot.counters),
            "startup_cpu_s": self.startup_cpu_s,
            "frames": {
                "published": self.camera.published if self.camera else 0,
                "dropped_busy": self.camera.dropped if self.camera else 0,
                "lockstep_acked": self.gate.acked_frames,
                "lockstep_dropped": self.gate.dropped_frames,
                "lockstep_released_for_control": self.gate.released_for_control,
            },  # fmt: skip
        }

    def stages_cpu(self) -> dict[str, dict[str, dict[str, float]]]:
        """Thread-CPU seconds per stage: the sim loop, the camera relay thread and the renderer child."""
        out = {"sim_loop": self.stages.snapshot()}
        if self.camera is not None:
            out["camera_relay"] = self.camera.stages.snapshot()
            out["renderer"] = self.camera.renderer_stages()
        return out

    def log_stats(self) -> None:
        s = self.stats()
        rx = {n: v["rx"] for n, v in s["links"].items()}
        log.info(
            "stats t=%.1f s rx=%s endpoint=%s autopilot=%s frames=%s",
            s["t_s"],
            rx,
            s["endpoint"],
            s["autopilot"],
            s["frames"],
        )

    def write_stats(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps({**self.stats(), "stages_cpu": self.stages_cpu()}, indent=2))

    def close(self) -> None:
        if self.camera is not None:
            self.camera.close()
