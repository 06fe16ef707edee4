"""Runs in Foxglove: ``juggle export`` (a log as MCAP) and the live stream of ``juggle run
--foxglove`` (the SDK's WebSocket server), from the same record-to-message conversion
(:mod:`juggle.foxglove.topics`)."""
