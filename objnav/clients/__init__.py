"""Typed clients, one per service, each over an injected ``httpx.Client``.

Every client's methods mirror the in-process calls of its service core and
return the same contract types, so the orchestrator runs unchanged against real
servers, in-process ``TestClient`` apps, or the cores directly.
"""
