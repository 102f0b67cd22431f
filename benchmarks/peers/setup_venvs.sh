#!/usr/bin/env bash
# Create one virtual environment per peer tool (their pins must not touch lipmotion's).
#   bash benchmarks/peers/setup_venvs.sh            # into $LIPMOTION_PEERS or ~/.cache/lipmotion-peers
# Peers: pylipsync 0.2.1 (a uLipSync port: MFCC templates of a/e/i/o/u + silence, needs librosa)
#        openfacefx 0.24.0 (its audio-only `energy` mode; numpy only)
set -euo pipefail
ROOT="${LIPMOTION_PEERS:-$HOME/.cache/lipmotion-peers}"
PY="${PYTHON:-python3}"
mkdir -p "$ROOT"
make_venv() {  # name requirement
  local dir="$ROOT/$1"
  if [ -x "$dir/bin/python" ] && "$dir/bin/python" -c "import $3" 2>/dev/null; then
    echo "$1: ready in $dir"; return
  fi
  "$PY" -m venv "$dir"
  "$dir/bin/pip" install -q --disable-pip-version-check "$2"
  echo "$1: installed $2 in $dir"
}
make_venv pylipsync "pylipsync==0.2.1" pylipsync
make_venv openfacefx "openfacefx==0.24.0" openfacefx
