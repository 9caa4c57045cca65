"""Key expressions, message types, the msgpack codec and the Transport interface."""
