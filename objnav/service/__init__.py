"""The thin HTTP edge every service shares: app factory, errors, metrics, dependencies."""
