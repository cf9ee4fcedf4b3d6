"""End-to-end applications behind CLI commands: the demo and the benchmark."""
