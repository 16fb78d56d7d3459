"""objnav services: one sub-package each (core, app, settings)."""
