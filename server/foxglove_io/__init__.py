"""Foxglove output of the backend: MCAP recordings, the live WebSocket view, MCAP replay.

What the backend publishes on Zenoh (state, events, camera, coverage) and every command it
receives go to one :class:`server.foxglove_io.sink.FoxgloveSink`, which turns them into
Foxglove's well-known messages on the channels of :mod:`server.foxglove_io.topics`, in a
writer thread. The sink's Foxglove context feeds an MCAP file (:mod:`.mcap_file`, ``--record
FILE.mcap``) and/or the live WebSocket server (:mod:`.live`, ``--foxglove-port``): the same
channels either way. :func:`server.foxglove_io.mcap_file.read_mcap_recording` reads the raw
JSON channels back for ``--replay FILE.mcap``.
"""
