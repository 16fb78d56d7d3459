"""objnav: zero-shot object-goal navigation as a set of HTTP services.

The shared package holds what every service needs: wire contracts, array
encoding, the Redis store, the service-app factory, typed clients, settings and
process management. Algorithm cores live in ``services/<name>/core``.
"""

__version__ = "0.1.0"
