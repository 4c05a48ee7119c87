"""The companion runtime: wires camera, detector, SORT, mission and MAVSDK together (all the I/O is here).

One task per stream in a TaskGroup: the autopilot link (connect, then one task per telemetry stream),
the frame loop and the 10 Hz status publisher. Per camera frame the loop: waits briefly for telemetry
stamped at the frame's stamp, runs the detector in the vision worker thread, updates SORT, steps the
mission, performs its actions and sends its setpoint through MAVSDK, and only then publishes the
``FrameAck`` (msgs/lockstep.py) echoing the setpoint exactly as it went on the wire. When no frame
arrives for ``camera.stale_after_s`` the loop steps the mission without one (camera stale).
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import zenoh
from mavsdk.asyncio import MavsdkError

from companion.autopilot_link import AutopilotLink
from companion.camera import DecodedFrame, OpenCvCameraSource, ZenohCameraSource, parse_source
from companion.config import CompanionConfig
from companion.control.geometry import yaw_of
from companion.mission import IDLE_TICK_PHASES, Action, Decision, Mission, Perception, VehicleView
from companion.perception.gates import gate_detections
from companion.perception.integrate import DarkFrameIntegrator, Shot
from companion.perception.pad_hint import PadHint
from companion.tracking import Sort, TargetSelector, Track
from msgs import (
    CompanionCommand,
    CompanionStatus,
    FrameAck,
    Keys,
    MessageError,
    SimControlReply,
    instance_ports,
)
from msgs.companion import CompanionOp, FrameDetections
from msgs.lockstep import as_f32
from msgs.profiling import StageClock, name_os_thread
from msgs.zenoh_session import connect_peer

log = logging.getLogger(__name__)

COMMAND_APPLY_TIMEOUT_S = 5.0  # a frame loop this busy is a fault; the reply says so


def endpoints(cfg: CompanionConfig) -> tuple[str, str, Keys, int]:
    """(MAVSDK URL, Zenoh endpoint, keys, sysid) from the config, defaults derived from the instance."""
    ports = instance_ports(cfg.link.instance)
    url = cfg.link.mavlink_url or f"udpin://0.0.0.0:{ports.mavlink_offboard_port}"
    zen = cfg.link.zenoh_connect or ports.zenoh_endpoint
    keys = Keys(cfg.link.key_prefix) if cfg.link.key_prefix else Keys.for_instance(cfg.link.instance)
    return url, zen, keys, ports.sysid


def _limit_torch_threads(n: int) -> None:
    """Vision worker start: torch's intra-op threads (the detector is torch; 1 on a shared computer)."""
    name_os_thread("comp-vision")
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(n)


class LatencyLog:
    """Frame-arrival-to-setpoint latencies and loop times, for the stats report."""

    def __init__(self) -> None:
        self.latency_s: list[float] = []
        self.loop_s: list[float] = []
        self.stage_s: dict[str, list[float]] = {"pose_wait": [], "detect": []}
        self.t_first: float | None = None
        self.t_last: float | None = None

    def add(self, frame: DecodedFrame, t_start: float, t_done: float) -> None:
        self.latency_s.append(t_done - frame.received_monotonic_s)
        self.loop_s.append(t_done - t_start)
        self.t_first = self.t_first or t_done
        self.t_last = t_done

    def summary(self) -> dict:
        if not self.latency_s:
            return {"frames": 0}
        lat, loop = np.array(self.latency_s) * 1e3, np.array(self.loop_s) * 1e3
        span = (self.t_last or 0) - (self.t_first or 0)
        return {
            "frames": len(lat),
            "latency_ms_p50": float(np.percentile(lat, 50)),
            "latency_ms_p99": float(np.percentile(lat, 99)),
            "loop_ms_p50": float(np.percentile(loop, 50)),
            "loop_ms_p99": float(np.percentile(loop, 99)),
            **{f"{k}_ms_p50": float(np.percentile(v, 50)) * 1e3 for k, v in self.stage_s.items() if v},
            "processed_fps": (len(lat) - 1) / span if span > 0 else 0.0,
            "sustainable_fps": 1e3 / float(np.percentile(loop, 50)),
        }


def _search_detector(cfg: CompanionConfig, detector):
    """The acquisition's search step over ``detector`` (:func:`companion.perception.tiled.search_detector`)."""
    from companion.perception.tiled import search_detector

    return search_detector(cfg.detector, detector)


class Runtime:
    def __init__(self, cfg: CompanionConfig, detector, stats_path: Path | None = None):
        self.cfg = cfg
        self.detector = detector
        self.stats_path = stats_path
        self.url, self.zenoh_endpoint, self.keys, sysid = endpoints(cfg)
        self.link = AutopilotLink(cfg.link, self.url, sysid)
        self.mission = Mission(cfg.mission, cfg.control)
        t = cfg.tracker
        self.sort = Sort(t.max_age, t.min_hits, t.iou_threshold)
        self.selector = TargetSelector()
        self.vision = ThreadPoolExecutor(
            1,
            thread_name_prefix="vision",
            initializer=_limit_torch_threads,
            initargs=(cfg.detector.num_threads,),
        )
        self.latency = LatencyLog()
        self.setpoint_seq = 0
        self.yaw_deg = 0.0
        self.status = CompanionStatus(stamp_us=0, phase=self.mission.phase)
        self._last_stamp_us: int | None = None
        self._last_tick = time.monotonic()
        self._last_frame_t = time.monotonic()
        self._frames_after = -math.inf
        self.frames_before_command = 0
        self.pose_timeouts = 0  # frames steered on older telemetry after pose_wait_s
        self.stages = StageClock()  # thread CPU per stage (benchmarks/campaign.py)
        self.search = _search_detector(cfg, detector)  # the acquisition's tiled search step, or None
        self.search_frames = 0  # frames that went through the search step
        self.focus_frames = 0  # of those, the ones searched around the tracked target (detector.search_focus)
        self.size_rejected = 0  # detections ignored for a size no pad of pad_side_m has at that height
        self.pad_hint = PadHint.from_config(cfg.detector)  # the landing site's survey, if given
        self.hint_rejected = 0  # detections ignored for lying farther than pad_hint_radius_m from it
        self.merged = 0  # detections merged into a better one of the same pad (merge_iou, merge_nested_ios)
        d = cfg.detector  # dark frames from a still camera: detect on the integration of the last N
        self.integrator = DarkFrameIntegrator(
            d.integrate_frames, d.integrate_dark_below, d.integrate_max_shift_px, d.integrate_white
        )
        self._target: Track | None = None  # the previous frame's target
        self.startup_cpu_s: float | None = None  # process CPU when the first 'land' was taken

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        self.session = connect_peer(self.zenoh_endpoint)
        try:
            self.source = self._make_source()
            self.source.start(loop)
            self.ack_pub = self.session.declare_publisher(self.keys.sim_frame_ack)
            self.status_pub = self.session.declare_publisher(self.keys.companion_status)
            self.detections_pub = self.session.declare_publisher(self.keys.companion_detections)
            self.queryable = self.session.declare_queryable(
                self.keys.companion_command, lambda q: self._on_command(q, loop)
            )
            log.info(
                "companion: mavlink %s, zenoh %s, keys %s", self.url, self.zenoh_endpoint, self.keys.prefix
            )
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self._link_task(tg))
                tg.create_task(self._frame_loop())
                tg.create_task(self._status_loop())
        finally:
            self.close()

    def _make_source(self):
        spec = self.cfg.camera.source
        if spec == "zenoh":
            return ZenohCameraSource(
                self.session, self.keys.camera_image, self.cfg.camera.max_payload_bytes, self.vision
            )
        return OpenCvCameraSource(parse_source(spec), self.cfg.camera)

    def close(self) -> None:
        if getattr(self, "source", None) is not None:
            self.source.close()
        self.link.close()
        self.session.close()
        self.vision.shutdown(wait=False, cancel_futures=True)
        self.write_stats()

    def write_stats(self) -> None:
        summary = self.latency.summary()
        src = getattr(self, "source", None)
        if src is not None:
            summary.update(frames_received=src.stats.received, frames_dropped=src.stats.dropped,
                           frames_before_command=self.frames_before_command,
                           pose_timeouts=self.pose_timeouts, search_frames=self.search_frames,
                           focus_frames=self.focus_frames, size_rejected=self.size_rejected,
                           hint_rejected=self.hint_rejected, merged=self.merged,
                           integrated_frames=self.integrator.integrated,
                           stale_poses_skipped=self.link.stale_poses_skipped)  # fmt: skip
        stages = {"loop": self.stages.snapshot()}
        if src is not None and hasattr(src, "stages"):
            stages["camera"] = src.stages.snapshot()
        summary.update(stages_cpu=stages, startup_cpu_s=self.startup_cpu_s)
        log.info("companion: stats %s", summary)
        if self.stats_path is not None:
            self.stats_path.write_text(json.dumps(summary, indent=2))

    async def _link_task(self, tg: asyncio.TaskGroup) -> None:
        await self.link.connect()
        for coro in self.link.stream_tasks():
            tg.create_task(coro)

    # --- commands and status -------------------------------------------------------------------------

    def _on_command(self, query: zenoh.Query, loop: asyncio.AbstractEventLoop) -> None:
        """Zenoh thread: decode, have the loop apply the command, reply once the mission has taken it
        (so a ground station that starts frames after the reply knows the next frame acts on it)."""
        try:
            cmd = CompanionCommand.decode(query.payload.to_bytes() if query.payload is not None else b"")
        except MessageError as exc:
            query.reply(query.key_expr, SimControlReply(ok=False, error=str(exc)).encode())
            return
        applied = threading.Event()
        refused: list[str] = []

        def apply() -> None:
            try:
                if (why := self._apply_command(cmd)) is not None:
                    refused.append(why)
            finally:
                applied.set()

        loop.call_soon_threadsafe(apply)
        if not applied.wait(COMMAND_APPLY_TIMEOUT_S):
            reply = SimControlReply(ok=False, error=f"{cmd.op.value}: the frame loop did not take it within "
                                    f"{COMMAND_APPLY_TIMEOUT_S:.0f} s (it still will)")  # fmt: skip
        elif refused:
            reply = SimControlReply(ok=False, error=f"{cmd.op.value} refused: {refused[0]}")
        else:
            reply = SimControlReply(ok=True, data={"op": cmd.op.value, "phase": self.mission.phase.value})
        query.reply(query.key_expr, reply.encode())

    def _apply_command(self, cmd: CompanionCommand) -> str | None:
        """Apply ``cmd`` (event loop); None if taken, else why not."""
        log.info("companion: command %s", cmd.op.value)
        if cmd.op is CompanionOp.LAND:
            if (why := self.mission.request_land()) is not None:
                log.info("companion: land refused: %s", why)
                return why
            if self.startup_cpu_s is None:
                self.startup_cpu_s = time.process_time()
            # a new landing starts afresh: no track, the first frame's dt is nominal, and its pose is one
            # received after this command (after a simulator reset, not the state before it)
            self.link.forget_pose()
            self.sort.reset()
            self.selector.reset()
            self._target = None
            self._last_stamp_us = None
            self._frames_after = (
                time.monotonic()
            )  # a frame that came before the command is not this landing's
            return None
        self.mission.request_abort()
        return None

    async def _status_loop(self) -> None:
        period = 1.0 / self.cfg.status.rate_hz
        while True:
            self.status_pub.put(self.status.encode())
            await asyncio.sleep(period)

    # --- the frame loop ------------------------------------------------------------------------------

    async def _frame_loop(self) -> None:
        """One mission step per frame; between frames, idle ticks at the status rate step only the
        phases that send no setpoint (so in lockstep every setpoint belongs to a frame), and a camera
        silent for ``stale_after_s`` steps the mission as stale (failsafe hold) at every tick."""
        tick_s = 1.0 / self.cfg.status.rate_hz
        self._last_frame_t = time.monotonic()
        while True:
            frame = await self.source.next_frame(tick_s)
            t_start = time.monotonic()
            if self._before_command(frame):
                continue
            stale = t_start - self._last_frame_t >= self.cfg.camera.stale_after_s
            if frame is not None:
                self._last_frame_t = t_start
            elif not stale and self.mission.phase not in IDLE_TICK_PHASES:
                continue  # between frames: the last setpoint keeps streaming (MAVSDK re-sends it)
            perception = await self._perceive(frame)
            if self._before_command(frame):  # a 'land' came while it was being looked at
                continue
            with self.stages.stage("control"):
                view = self.link.telemetry.view(self.cfg.link.camera_above_range_zero_m)
                decision = self.mission.step(view, perception, self._dt_s(frame, t_start))
            t_send = time.thread_time_ns()
            sent = await self._execute(decision, view)
            self.stages.add("setpoint", time.thread_time_ns() - t_send)  # MAVSDK's Python side, this thread
            if frame is not None and isinstance(self.source, ZenohCameraSource):
                with self.stages.stage("ack"):
                    self._ack(frame, sent)
            if frame is not None and log.isEnabledFor(logging.DEBUG):
                box = None if perception.target is None else perception.target.box_xyxy_px
                log.debug("frame %d stamp %d att %d q %r pos %r box %r phase %s cmd %r", frame.seq, frame.stamp_us,
                          self.link.telemetry.attitude_stamp_us, view.q_wxyz, view.pos_ned_m, box, decision.phase.value, sent)  # fmt: skip
            if frame is not None:
                self.latency.add(frame, t_start, time.monotonic())
            self._update_status(view, perception, decision, sent)

    def _before_command(self, frame: DecodedFrame | None) -> bool:
        """A frame that arrived before the 'land' that started this landing: dropped, counted."""
        if frame is None or frame.received_monotonic_s >= self._frames_after:
            return False
        self.frames_before_command += 1
        return True

    def _dt_s(self, frame: DecodedFrame | None, now: float) -> float:
        wall_dt, self._last_tick = now - self._last_tick, now
        if frame is None or not self.source.stamps_on_autopilot_clock:
            return wall_dt
        last, self._last_stamp_us = self._last_stamp_us, frame.stamp_us
        if last is None or frame.stamp_us <= last:  # first frame (or a clock reset): nominal, not wall
            return self.cfg.camera.nominal_period_s
        return (frame.stamp_us - last) * 1e-6

    def _detect(self, shot: Shot, k, search: bool = False, focus=None):
        """Vision thread: the dark-frame integration (``detector.integrate_frames``), then the detector
        (or the search step, around ``focus`` if given), their thread CPU counted as the ``detect`` stage."""
        with self.stages.stage("detect"):
            image_bgr, _ = self.integrator.push(shot, k)
            return self.search.detect(image_bgr, focus) if search else self.detector.detect(image_bgr)

    def _focus(self, search: bool):
        """The tracked target's box for the search step to look at (``detector.search_focus``), else None."""
        if not search or not self.cfg.detector.search_focus or self._target is None:
            return None
        return tuple(float(v) for v in self._target.box_xyxy_px)

    def _searching(self) -> bool:
        """The search step runs while no target is tracked, while the target is too small for the plain
        detector (near the top of the start box), and on a frame after one that did not see the target:
        what the crops found is not lost by the plain detector's misses (found, lost, found again by the
        search, it would never leave the acquisition's hold)."""
        if self.search is None:
            return False
        t = self._target
        if t is None or t.time_since_update > 0:
            return True
        b = t.box_xyxy_px
        return min(b[2] - b[0], b[3] - b[1]) < self.cfg.detector.search_below_px

    async def _perceive(self, frame: DecodedFrame | None) -> Perception:
        if frame is None:
            stale = time.monotonic() - self._last_frame_t >= self.cfg.camera.stale_after_s
            return Perception(frame=False, camera_stale=stale)
        at_stamp = self.link.telemetry.connected and self.source.stamps_on_autopilot_clock
        t0 = time.monotonic()
        if at_stamp and not await self.link.pose_at(frame.stamp_us, self.cfg.link.pose_wait_s):
            self.pose_timeouts += 1
            log.debug("frame %d: no telemetry at its stamp yet; using the newest", frame.seq)
        t1 = time.monotonic()
        view = self.link.telemetry.view(self.cfg.link.camera_above_range_zero_m)
        shot = Shot(frame.image_bgr, view.pos_ned_m, view.q_wxyz, view.height_m)
        try:
            search = self._searching()
            focus = self._focus(search)
            self.search_frames += search
            self.focus_frames += focus is not None
            dets = await asyncio.get_running_loop().run_in_executor(
                self.vision, self._detect, shot, frame.intrinsics, search, focus
            )
            self.latency.stage_s["pose_wait"].append(t1 - t0)
            self.latency.stage_s["detect"].append(time.monotonic() - t1)
        except Exception:
            log.exception("frame %d: detector failed", frame.seq)
            return Perception(frame=True, camera_stale=False, detector_ok=False, intrinsics=frame.intrinsics)
        c = self.cfg.detector
        height_m = view.height_m
        confident = [d for d in dets if d.confidence >= c.min_confidence]
        k = frame.intrinsics
        g = gate_detections([d.box_xyxy_px for d in confident], [d.confidence for d in confident], k,
                            view.q_wxyz, view.pos_ned_m, height_m, c.pad_side_m, c.size_gate_ratio,
                            self.pad_hint, (c.merge_iou, c.merge_nested_ios))  # fmt: skip
        self.size_rejected += g.size_rejected
        self.hint_rejected += g.hint_rejected
        self.merged += g.merged
        keep = [(tuple(float(v) for v in b), confident[i].confidence, confident[i].box_std_px)
                for b, i in zip(g.boxes, g.source, strict=True)]  # fmt: skip
        with self.stages.stage("track"):
            tracks = self.sort.update(keep)
            target = self.selector.select(tracks, (k.cx, k.cy))
        self._target = target
        self._publish_detections(frame, keep, target)
        return Perception(frame=True, camera_stale=False, target=target, intrinsics=k)

    def _publish_detections(self, frame: DecodedFrame, keep: list, target: Track | None) -> None:
        """What this frame showed the companion, stamped with the frame (recordings draw it on the frame)."""
        msg = FrameDetections(
            seq=frame.seq, stamp_us=frame.stamp_us, boxes_px=tuple(tuple(float(x) for x in b) for b, _, _ in keep),
            confidences=tuple(float(c) for _, c, _ in keep), track_id=None if target is None else target.track_id,
            track_box_px=None if target is None else tuple(float(x) for x in target.box_xyxy_px),
        )  # fmt: skip
        self.detections_pub.put(msg.encode())

    async def _execute(self, d: Decision, view: VehicleView) -> tuple[int, tuple[float, float, float]] | None:
        """Perform the decision's actions, then its setpoint; returns (setpoint_seq, velocity) if one went out."""
        if not self.link.telemetry.connected or self.link.action is None:
            return None
        vel = None if d.vel_ned_m_s is None else tuple(as_f32(v) for v in d.vel_ned_m_s)
        sent = False
        for action in d.actions:
            try:
                if action is Action.START_OFFBOARD:
                    if view.q_wxyz is not None:
                        self.yaw_deg = as_f32(math.degrees(yaw_of(view.q_wxyz)))
                    await self.link.send_velocity(np.array(vel), self.yaw_deg)  # setpoint first
                    sent = True
                    await self.link.offboard.start()
                elif action is Action.ARM:
                    await self.link.action.arm()
                elif action is Action.TAKEOFF:
                    await self.link.action.set_takeoff_altitude(self.cfg.mission.takeoff_height_m)
                    await self.link.action.takeoff()
                elif action is Action.LAND:
                    await self.link.action.land()
                elif action is Action.STOP_OFFBOARD:
                    await self.link.offboard.stop()
                elif action is Action.DISARM:
                    await self.link.action.disarm()
            except MavsdkError as exc:
                self.mission.action_failed(action, view.t_s, str(exc))
                return None
        if vel is None:
            return None
        if not sent:
            try:
                await self.link.send_velocity(np.array(vel), self.yaw_deg)
            except MavsdkError as exc:
                log.warning("setpoint refused by MAVSDK: %s", exc)
                return None
        self.setpoint_seq += 1
        return self.setpoint_seq, vel

    def _ack(self, frame: DecodedFrame, sent: tuple[int, tuple[float, float, float]] | None) -> None:
        if sent is None:
            ack = FrameAck(seq=frame.seq, stamp_us=frame.stamp_us)
        else:
            ack = FrameAck(frame.seq, frame.stamp_us, sent[0], sent[1], self.yaw_deg, None, False)
        self.ack_pub.put(ack.encode())

    def _update_status(self, view: VehicleView, p: Perception, d: Decision, sent) -> None:
        t: Track | None = p.target
        src = self.source.stats
        self.status = CompanionStatus(
            stamp_us=int(view.t_s * 1e6),
            phase=d.phase,
            track_id=None if t is None else t.track_id,
            track_box_px=None if t is None else t.box_xyxy_px,
            confidence=None if t is None else t.confidence,
            uncertainty_px=None if t is None else t.box_std_px,
            error_ned_m=None if d.error is None else tuple(float(x) for x in d.error.error_ned_m),
            cmd_vel_ned_m_s=None if sent is None else sent[1],
            frames_received=src.received,
            frames_dropped=src.dropped,
            reason=d.reason,
        )
