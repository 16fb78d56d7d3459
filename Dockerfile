# One image for every objnav service; the service is chosen by the command (`objnav serve <name>`).
FROM python:3.11-slim-bookworm

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_DISABLE_PIP_VERSION_CHECK=1 \
    HF_HUB_OFFLINE=1 YOLO_OFFLINE=1
# EGL + Mesa for the simulator's OpenGL renderer on the CPU; libgl for OpenCV.
RUN apt-get update && apt-get install -y --no-install-recommends \
        libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 libglib2.0-0 curl \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY requirements.txt requirements-nodeps.txt ./
RUN pip install --no-cache-dir -r requirements.txt \
    && pip install --no-cache-dir --no-deps -r requirements-nodeps.txt
COPY pyproject.toml README.md ./
COPY objnav ./objnav
COPY services ./services
RUN pip install --no-cache-dir --no-deps -e .
# The detector's default runtime on CPU is onnxruntime on the shipped weights' ONNX export; make it
# now, into a folder every user of the image reads (the service user cannot write under /app).
ENV OBJNAV_DETECTOR_ONNX_CACHE_DIR=/app/.objnav/detector
RUN python -c "from services.detector.backends import make_backend; \
from services.detector.settings import DetectorSettings; make_backend(DetectorSettings()).load()"

RUN useradd --create-home objnav && mkdir -p /data && chown objnav /data
USER objnav
CMD ["objnav", "serve", "orchestrator"]
