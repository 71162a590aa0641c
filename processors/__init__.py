"""The processor runtime and one module per processor."""
