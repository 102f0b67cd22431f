#!/usr/bin/env bash
# Start what the live tests need on a machine without a sound card or a display:
#   - PulseAudio with a null sink "vsink" and a source "vmic" that records it (a virtual
#     microphone: whatever is played to vsink is captured from vmic), both the defaults;
#   - a silent low-latency stream kept playing into vsink: an idle null sink runs with a
#     2-second latency, and a stream that joins it then stalls for up to 2 s; with one
#     low-latency client always connected, new streams start at once;
#   - Xvfb on :99 (unless DISPLAY is already set) for the window test.
#
# Source it, so the variables reach the caller:   source .ci/start-audio.sh
# (run as a script it prints the export lines instead: eval "$(bash .ci/start-audio.sh)").
# apt: pulseaudio pulseaudio-utils libasound2-plugins libportaudio2 xvfb
# Idempotent: what already runs is reused.

_lm_start_audio() {
  local runtime="${LIPMOTION_PULSE_RUNTIME:-/tmp/lipmotion-pulse}"
  if [ -z "${XDG_RUNTIME_DIR:-}" ] || ! pactl info >/dev/null 2>&1; then
    export XDG_RUNTIME_DIR="$runtime"
  fi
  mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
  if ! pactl info >/dev/null 2>&1; then
    pulseaudio -D -n --exit-idle-time=-1 --disallow-exit \
      --load=module-native-protocol-unix \
      --load="module-null-sink sink_name=vsink rate=48000 channels=1" \
      --load="module-remap-source master=vsink.monitor source_name=vmic" 2>/dev/null || true
    for _ in $(seq 50); do pactl info >/dev/null 2>&1 && break; sleep 0.1; done
  fi
  if ! pactl info >/dev/null 2>&1; then
    echo "start-audio: PulseAudio did not start" >&2
    return 1
  fi
  local sinks sources
  sinks="$(pactl list short sinks)"
  sources="$(pactl list short sources)"
  if ! grep -qw "vsink" <<<"$sinks"; then
    pactl load-module module-null-sink sink_name=vsink rate=48000 channels=1 >/dev/null
  fi
  if ! grep -qw "vmic" <<<"$sources"; then
    pactl load-module module-remap-source master=vsink.monitor source_name=vmic >/dev/null
  fi
  pactl set-default-sink vsink
  pactl set-default-source vmic
  local keeper="$XDG_RUNTIME_DIR/lipmotion-keeper.pid"
  if ! { [ -f "$keeper" ] && kill -0 "$(cat "$keeper")" 2>/dev/null; }; then
    nohup pacat --playback --device=vsink --latency-msec=20 --rate=48000 --channels=1 \
      --format=s16le /dev/zero >/dev/null 2>&1 &
    echo $! > "$keeper"
  fi
  if [ -z "${DISPLAY:-}" ]; then
    export DISPLAY=:99
    # an Xvfb killed earlier leaves its lock and socket behind: clear them if its process is gone
    if [ -f /tmp/.X99-lock ] && ! kill -0 "$(tr -d ' ' < /tmp/.X99-lock)" 2>/dev/null; then
      rm -f /tmp/.X99-lock /tmp/.X11-unix/X99
    fi
    if ! xdpyinfo >/dev/null 2>&1 && [ ! -e /tmp/.X11-unix/X99 ]; then
      nohup Xvfb :99 -screen 0 1280x1024x24 +extension GLX -nolisten tcp >/dev/null 2>&1 &
      for _ in $(seq 50); do [ -e /tmp/.X11-unix/X99 ] && break; sleep 0.1; done
    fi
  fi
  export PULSE_SINK=vsink PULSE_SOURCE=vmic
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  set -euo pipefail
  _lm_start_audio >&2
  echo "export XDG_RUNTIME_DIR=$XDG_RUNTIME_DIR DISPLAY=$DISPLAY PULSE_SINK=vsink PULSE_SOURCE=vmic"
else
  _lm_start_audio
fi
