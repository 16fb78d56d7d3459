"""Scorer cores: descriptions (pure), language-model loading and scoring (torch, no HTTP/Redis)."""
