"""The upper level: a web operator station over Zenoh."""
