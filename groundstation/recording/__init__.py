"""Flights you can watch: MCAP recordings and a live Foxglove WebSocket view, with Foxglove schemas.

``McapRecording(session, keys, path)`` records one vehicle from its Zenoh keys until ``close()``;
``python -m groundstation view --live`` serves the same channels over WebSocket on loopback;
``python -m groundstation view FILE.mcap`` summarises a recording. See ``recorder`` for the channels.
"""

from groundstation.recording.recorder import McapRecording, Recorder

__all__ = ["McapRecording", "Recorder"]
