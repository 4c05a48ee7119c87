"""``python -m groundstation view``: watch a flight in the Foxglove app.

    python -m groundstation view --live                      # instance 0: ws://127.0.0.1:8765
    python -m groundstation view --live --zenoh-connect tcp/127.0.0.1:7447 --port 8765 --out live.mcap
    python -m groundstation view out/launch/recording.mcap   # what a recording holds

``--live`` joins the vehicle's Zenoh peers and serves the recording channels (camera, detections, track,
true pad box, pose, scene, truth, companion status; see ``groundstation.recording.recorder``) over a
Foxglove WebSocket on loopback: in Foxglove, "Open connection" → "Foxglove WebSocket" → the URL printed.
A recording file is opened in Foxglove directly ("Open local file"); given one, this prints its channels.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from pathlib import Path

from msgs import Keys, instance_ports

log = logging.getLogger(__name__)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m groundstation view", description=__doc__.splitlines()[0])
    ap.add_argument("recording", nargs="?", help="an .mcap file to summarise (without --live)")
    ap.add_argument("--live", action="store_true", help="serve the live channels over Foxglove WebSocket")
    ap.add_argument(
        "--instance", type=int, default=0, help="vehicle instance N (keys vtol/{N+1}, port 7447+N)"
    )
    ap.add_argument("--zenoh-connect", help="endpoint of the SITL's peer (default tcp/127.0.0.1:7447+N)")
    ap.add_argument("--host", default="127.0.0.1", help="WebSocket address (loopback by default)")
    ap.add_argument("--port", type=int, default=8765, help="WebSocket port (0: any free port)")
    ap.add_argument("--out", help="also write what is served to this .mcap file")
    ap.add_argument("--duration-s", type=float, help="stop after this long (default: until Ctrl-C)")
    return ap


def summarise(path: Path) -> list[dict]:
    """Per channel: topic, schema name, message count, first and last log time (s)."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        raise ValueError(f"{path}: no MCAP summary (an unfinished recording?)")
    rows = []
    counts = summary.statistics.channel_message_counts
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        rows.append({"topic": ch.topic, "schema": schema.name if schema else "", "count": counts.get(cid, 0)})
    t0, t1 = summary.statistics.message_start_time, summary.statistics.message_end_time
    print(
        f"{path}: {summary.statistics.message_count} messages, {t0 / 1e9:.2f}-{t1 / 1e9:.2f} s (autopilot clock)"
    )
    for r in rows:
        print(f"  {r['topic']:<22} {r['schema']:<28} {r['count']:>7}")
    return rows


def serve_live(args: argparse.Namespace, stop: threading.Event) -> dict[str, int]:
    import foxglove

    from groundstation.recording.recorder import Recorder
    from msgs.zenoh_session import connect_peer

    keys = Keys.for_instance(args.instance)
    endpoint = args.zenoh_connect or instance_ports(args.instance).zenoh_endpoint
    ctx = foxglove.Context()
    server = foxglove.start_server(name="vtol-landing", host=args.host, port=args.port, context=ctx)
    writer = foxglove.open_mcap(args.out, allow_overwrite=True, context=ctx) if args.out else None
    session = connect_peer(endpoint)
    rec = Recorder(session, keys, ctx)
    print(f"view: serving {keys.prefix} from {endpoint} on ws://{args.host}:{server.port}", flush=True)
    deadline = time.monotonic() + args.duration_s if args.duration_s is not None else None
    try:
        while not stop.wait(0.2):
            if deadline is not None and time.monotonic() >= deadline:
                break
    finally:
        rec.close()
        session.close()
        if writer is not None:
            writer.close()
        server.stop()
    print(f"view: sent {dict(rec.counts)}", flush=True)
    return dict(rec.counts)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if not args.live:
        if not args.recording:
            print("view: give a recording (.mcap) or --live", file=sys.stderr)
            return 2
        try:
            summarise(Path(args.recording))
        except (OSError, ValueError) as exc:
            print(f"view: {exc}", file=sys.stderr)
            return 1
        return 0
    stop = threading.Event()
    try:
        serve_live(args, stop)
    except KeyboardInterrupt:
        stop.set()
    return 0


if __name__ == "__main__":
    sys.exit(main())
