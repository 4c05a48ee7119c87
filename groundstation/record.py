"""``python -m groundstation record --instance N --out DIR``: save camera frames received over Zenoh.

Each frame becomes ``DIR/frame_<seq>.<ext>`` (the payload as received, not re-encoded) and one line of
``DIR/frames.jsonl``: the camera header plus ``recv_wall_us`` (this machine's wall clock on arrival),
so rates and latencies can be computed afterwards. Frames with a bad header or payload are counted
and skipped, never written. Stops after ``--count`` frames or ``--duration-s`` seconds.
"""

from __future__ import annotations

import argparse
import json
import logging
import queue
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import zenoh

from msgs.camera import CameraFrame
from msgs.errors import MessageError
from msgs.keys import Keys, instance_ports
from msgs.zenoh_session import connect_peer

log = logging.getLogger(__name__)

_EXT = {"jpeg": "jpg", "png": "png", "mono8": "raw", "bgr8": "raw"}


@dataclass(frozen=True)
class RecordResult:
    received: int
    rejected: int
    elapsed_s: float


def record(session: zenoh.Session, key: str, out: Path, count: int | None, duration_s: float) -> RecordResult:
    """Subscribe to ``key`` and write frames into ``out`` until ``count`` frames or ``duration_s`` pass."""
    out.mkdir(parents=True, exist_ok=True)
    inbox: queue.SimpleQueue = queue.SimpleQueue()

    def on_sample(sample: zenoh.Sample) -> None:
        att = sample.attachment
        inbox.put(
            (time.time_ns() // 1000, sample.payload.to_bytes(), None if att is None else att.to_bytes())
        )

    received = rejected = 0
    t0 = time.monotonic()
    sub = session.declare_subscriber(key, on_sample)
    try:
        with (out / "frames.jsonl").open("a") as index:
            while (count is None or received < count) and time.monotonic() - t0 < duration_s:
                try:
                    recv_us, payload, attachment = inbox.get(timeout=0.1)
                except queue.Empty:
                    continue
                try:
                    frame = CameraFrame.from_wire(payload, attachment)
                except MessageError as exc:
                    rejected += 1
                    log.warning("rejected a frame: %s", exc)
                    continue
                name = f"frame_{frame.header.seq:06d}.{_EXT[frame.header.encoding]}"
                (out / name).write_bytes(frame.payload)
                index.write(
                    json.dumps({**asdict(frame.header), "file": name, "recv_wall_us": recv_us}) + "\n"
                )
                received += 1
    finally:
        sub.undeclare()
    return RecordResult(received, rejected, time.monotonic() - t0)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m groundstation record", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--instance", type=int, default=0, help="vehicle instance N (key vtol/{N+1}, port 7447+N)"
    )
    ap.add_argument("--out", type=Path, required=True, help="directory for the frames and frames.jsonl")
    ap.add_argument(
        "--zenoh-connect", default=None, help="endpoint of the SITL's peer (default tcp/127.0.0.1:7447+N)"
    )
    ap.add_argument("--count", type=int, default=None, help="stop after this many frames")
    ap.add_argument("--duration-s", type=float, default=3600.0, help="stop after this long, s")
    return ap


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    args = _parser().parse_args(argv)
    try:
        ports = instance_ports(args.instance)
    except ValueError as exc:
        print(f"record: {exc}", file=sys.stderr)
        return 2
    if args.count is not None and args.count < 1:
        print("record: --count must be >= 1", file=sys.stderr)
        return 2
    connect = args.zenoh_connect or ports.zenoh_endpoint
    key = Keys.for_instance(args.instance).camera_image
    with connect_peer(connect) as session:
        print(f"RECORDING {key} from {connect}", flush=True)
        res = record(session, key, args.out, args.count, args.duration_s)
    rate = res.received / res.elapsed_s if res.elapsed_s > 0 else 0.0
    print(
        f"recorded {res.received} frames ({res.rejected} rejected) in {res.elapsed_s:.1f} s "
        f"({rate:.1f} frames/s) into {args.out}",
        flush=True,
    )
    return 0 if res.received > 0 else 1
