"""Planner core: the FMM local policy (numpy, scikit-fmm, cv2; no HTTP, no Redis)."""
