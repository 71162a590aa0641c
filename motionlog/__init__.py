"""motionlog: record, sync, replay and view human-motion sessions."""
