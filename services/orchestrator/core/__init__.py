"""Orchestrator cores: the episode loop, policies, frontier selection, run summaries (no HTTP/Redis)."""
