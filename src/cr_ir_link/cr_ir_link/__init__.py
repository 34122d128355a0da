"""The IR link of one robot: port geometry and the paper's request/acknowledge/confirm handshake."""
