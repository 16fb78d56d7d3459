"""Detector cores: image decoding, category vocabulary, and the detection backends.

Nothing here imports FastAPI, Redis or httpx; ultralytics and torch are imported
lazily by the YOLO backend only.
"""
