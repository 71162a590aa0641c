"""Getting samples in: sources, importers, the simulated rig, clock sync, the recorder."""
