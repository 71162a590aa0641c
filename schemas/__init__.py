"""Message types, codec, channel catalogue, the MCAP log and the bus contract."""
