"""Playing logs onto the bus, collecting outputs, orchestrating processors, the Rerun view."""
