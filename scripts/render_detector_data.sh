#!/usr/bin/env bash
# Render the detector's training and evaluation frames (docs/detector.md, "Training and evaluation
# data"): one house per folder, one house per process, JOBS at a time. Resumable: a house whose
# folder already has its summary.json (written last) is skipped; a half-written one is rendered again.
#
#   scripts/render_detector_data.sh OUT_DIR [JOBS] [TASK]
#
# TASK: detect (boxes, the default) or segment (each instance's outline polygon: YOLOv8-seg labels).
#
# OUT_DIR/train/<seed>          procedural TRAIN seeds 0-199 (seed 36: in-training validation), 20 frames
# OUT_DIR/gibson_train/<House>  the 20 detector-train Gibson houses (Wainscott: in-training validation), 40
# OUT_DIR/val48/<seed>          procedural VALIDATION seeds 100000-100047, 20 frames (held out)
# OUT_DIR/gibson_eval/<House>   the 5 held-out Gibson houses, 60 frames (held out)
set -euo pipefail
OUT="${1:?usage: scripts/render_detector_data.sh OUT_DIR [JOBS] [TASK]}"
JOBS="${2:-2}"
TASK="${3:-detect}"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="${OBJNAV_PYTHON_BIN:-$ROOT/.venv/bin/python}"
mkdir -p "$OUT"

# the Gibson split rule of services.detector.datasets.gibson_detector_split, on the imported houses
mapfile -t SPLIT < <(cd "$ROOT" && "$PY" - <<'EOF'
from services.detector.datasets import gibson_detector_split
from services.sim.gibson.cli import expand_scenes
houses = [s.split(":", 1)[1] for s in expand_scenes("gibson:*")]
train, held = gibson_detector_split(houses)
print(" ".join(train))
print(" ".join(held))
EOF
)
read -r -a GIBSON_TRAIN <<< "${SPLIT[0]}"
read -r -a GIBSON_HELD <<< "${SPLIT[1]}"

{
  # the held-out sets first: the shipped weights can be evaluated before the training set is done
  for s in $(seq 100000 100047); do echo "val48/$s --seeds $s-$s --frames 20"; done
  for h in "${GIBSON_HELD[@]}"; do echo "gibson_eval/$h --scenes gibson:$h --frames 60"; done
  for s in $(seq 0 199); do echo "train/$s --seeds $s-$s --frames 20"; done
  for h in "${GIBSON_TRAIN[@]}"; do echo "gibson_train/$h --scenes gibson:$h --frames 40"; done
} | OUT="$OUT" PY="$PY" ROOT="$ROOT" TASK="$TASK" xargs -P "$JOBS" -L 1 bash -c '
  part="$0"; dir="$OUT/$part"
  [ -f "$dir/summary.json" ] && exit 0
  rm -rf "$dir"; mkdir -p "$(dirname "$dir")"
  cd "$ROOT" && "$PY" -m objnav sim dataset "$@" --val-fraction 0 --task "$TASK" --out "$dir" > "$dir.log" 2>&1 \
    && rm -f "$dir.log" && echo "$part" \
    || { echo "$part FAILED (see $dir.log)" >&2; exit 255; }
'
