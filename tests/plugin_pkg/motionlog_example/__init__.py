"""An example motionlog plug-in package (found through entry points)."""
