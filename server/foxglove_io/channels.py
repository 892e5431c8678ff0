"""One Foxglove context's channels: every topic of :func:`topics.channel_schemas` on it."""

from __future__ import annotations

import foxglove

from server.foxglove_io.topics import channel_schemas


class ChannelSet:
    """The recording's channels on one context (an MCAP file's or the live server's).

    Messages are logged already encoded, so that one encoding serves every context.
    """

    def __init__(self, context: foxglove.Context) -> None:
        self.context = context
        self._channels = {
            topic: foxglove.Channel(
                topic, schema=schema, message_encoding=encoding, context=context
            ).base
            for topic, (schema, encoding) in channel_schemas().items()
        }

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Log one encoded message on ``topic``."""
        self._channels[topic].log(data, log_time_ns)

    def wanted(self, topic: str) -> bool:
        """Whether any sink (a file, a subscribed live client) takes ``topic`` now."""
        return self._channels[topic].has_sinks()

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
