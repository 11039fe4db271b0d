#!/usr/bin/env bash
# A screenshot of the real Rerun viewer showing an .rrd file, headless (for the README).
#
#   scripts/screenshot.sh FILE.rrd OUT.png [WIDTHxHEIGHT] [SECONDS]
#
# Starts Xvfb on a free display, opens FILE.rrd in the viewer of the pinned Python wheel
# (.venv/bin/rerun, see scripts/python-env.sh) in a window of WIDTHxHEIGHT (default 1600x1000)
# that fills the virtual screen, waits SECONDS (default 20) for it to load and render under
# Mesa's software Vulkan (lavapipe), captures the screen and writes a palette PNG of
# WIDTHxHEIGHT pixels to OUT.png. Fails, printing the viewer's log, if the viewer exits early
# or the screen comes out blank.
#
# SHOT=viewer instead has the viewer take the picture itself (rerun --screenshot-to): it draws
# at twice the resolution, without the window buttons and the "Software rasterizer" / "Docker"
# badges, and is scaled down to WIDTHxHEIGHT (as the README's picture); but it takes it 10
# frames after start (10-15 s under lavapipe; SECONDS is then only the time limit), whether
# or not a large file has loaded by then.
#
# Needs these Debian packages and installs the missing ones (apt-get, as root or with sudo):
#   xvfb                  the virtual X server
#   mesa-vulkan-drivers   lavapipe, the software Vulkan driver the viewer renders with
#   libvulkan1            the Vulkan loader the viewer opens at run time
#   libgl1-mesa-dri libegl1 libegl-mesa0   software GL/EGL the viewer probes (its GL
#                         renderer itself fails under llvmpipe: no R32Float render target)
#   libx11-xcb1 libxcursor1 libxi6 libxkbcommon-x11-0 libxrandr2   X libraries it opens
#   x11-apps              xwd, the screen capture
#   imagemagick           convert: the capture to PNG
#   optipng               shrinks the PNG
#
# Environment: RERUN=path (the viewer; default .venv/bin/rerun, else rerun on PATH),
# SHOT=screen|viewer (default screen), COLORS=N (palette size, default 256; 0: full colour),
# POINTER=X,Y (SHOT=screen: the pointer there before the capture, to show a hover; needs
# xdotool), CLICK=1 (with POINTER: click there, selecting what is under it).
set -euo pipefail

usage() {
  echo "usage: $0 FILE.rrd OUT.png [WIDTHxHEIGHT] [SECONDS]" >&2
  exit 2
}
[ $# -ge 2 ] && [ $# -le 4 ] || usage
rrd=$1
out=$2
size=${3:-1600x1000}
seconds=${4:-20}
[[ $size =~ ^([0-9]+)x([0-9]+)$ ]] || { echo "screenshot: size '$size' is not WIDTHxHEIGHT" >&2; exit 2; }
w=${BASH_REMATCH[1]} h=${BASH_REMATCH[2]}
[[ $seconds =~ ^[0-9]+$ ]] || { echo "screenshot: SECONDS '$seconds' is not a whole number" >&2; exit 2; }
[ -f "$rrd" ] || { echo "screenshot: no such file: $rrd" >&2; exit 2; }
rrd=$(realpath "$rrd")
shot=${SHOT:-screen}
case $shot in screen | viewer) ;; *) echo "screenshot: SHOT is screen or viewer, not '$shot'" >&2; exit 2 ;; esac
colors=${COLORS:-256}

root=$(cd "$(dirname "$0")/.." && pwd)
rerun=${RERUN:-}
if [ -z "$rerun" ]; then
  if [ -x "$root/.venv/bin/rerun" ]; then rerun=$root/.venv/bin/rerun
  elif command -v rerun >/dev/null; then rerun=$(command -v rerun)
  else
    echo "screenshot: no Rerun viewer: run scripts/python-env.sh (it puts it in .venv/bin/rerun) or set RERUN" >&2
    exit 1
  fi
fi

# The viewer shows its welcome screen, logging nothing, for a file that is not a recording.
[ "$(head -c 3 "$rrd")" = RRF ] || { echo "screenshot: $rrd is not an .rrd file" >&2; exit 1; }
verify=$("$rerun" rrd verify "$rrd" 2>&1) || { echo "screenshot: $verify" >&2; exit 1; }

# --- packages -------------------------------------------------------------------------------
packages=(xvfb mesa-vulkan-drivers libvulkan1 libgl1-mesa-dri libegl1 libegl-mesa0
          libx11-xcb1 libxcursor1 libxi6 libxkbcommon-x11-0 libxrandr2
          x11-apps imagemagick optipng)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q '^install ok installed$' || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "== screenshot: installing ${missing[*]}"
  if [ "$(id -u)" -eq 0 ]; then sudo=()
  elif command -v sudo >/dev/null; then sudo=(sudo)
  else
    echo "screenshot: not root and no sudo; install them: apt-get install ${missing[*]}" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# ImageMagick's own convert by path: something earlier on PATH may stand in for it.
convert=/usr/bin/convert
[ -x "$convert" ] || convert=$(command -v convert-im6.q16 || command -v convert)

# --- Xvfb and the viewer --------------------------------------------------------------------
tmp=$(mktemp -d "${TMPDIR:-/tmp}/vrm-screenshot.XXXXXX")
xvfb_pid=
viewer_pid=
stop() { # stop PID: TERM to its process group, up to 5 s, then KILL
  local pid=$1 i
  kill -0 "$pid" 2>/dev/null || { wait "$pid" 2>/dev/null || true; return 0; }
  kill -TERM -- "-$pid" 2>/dev/null || kill -TERM "$pid" 2>/dev/null || true
  for i in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -KILL -- "-$pid" 2>/dev/null || kill -KILL "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
}
cleanup() {
  [ -z "$viewer_pid" ] || stop "$viewer_pid"
  [ -z "$xvfb_pid" ] || stop "$xvfb_pid"
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# -displayfd: Xvfb picks a free display itself and writes its number once it is ready.
# -extension Composite (SHOT=screen): with Composite the viewer gets a transparent 32-bit
# window, and what lavapipe presents to that never reaches the screen (the capture is all
# black). SHOT=viewer reads its picture back from the GPU and needs Composite instead:
# without it the window's doubling for the screenshot fails ("Surface width and height must
# be within the maximum supported texture size", requested 40000x40000) and that error's
# toast is in the picture.
xvfb_args=()
[ "$shot" = viewer ] || xvfb_args=(-extension Composite)
setsid Xvfb -displayfd 3 -screen 0 "${w}x${h}x24" "${xvfb_args[@]}" -nolisten tcp -noreset \
  3>"$tmp/display" >"$tmp/xvfb.log" 2>&1 &
xvfb_pid=$!
for _ in $(seq 100); do [ -s "$tmp/display" ] && break; sleep 0.1; done
if ! [ -s "$tmp/display" ]; then
  echo "screenshot: Xvfb did not start:" >&2
  cat "$tmp/xvfb.log" >&2
  exit 1
fi
display=:$(head -n1 "$tmp/display")

mkdir -m 700 "$tmp/xdg"
args=("$rrd" --renderer vulkan --window-size "$size" --port auto --bind 127.0.0.1)
[ "$shot" = screen ] || args+=(--screenshot-to "$tmp/viewer.png")
start=$(date +%s)
# setsid: its own process group, so that stopping it stops the real binary too (.venv/bin/rerun
# is a Python wrapper that leaves it running when killed). --port auto: a new viewer even when
# one already listens on 9876 (otherwise the file goes to that one and this one exits).
env -u WAYLAND_DISPLAY NO_COLOR=1 DISPLAY="$display" XDG_RUNTIME_DIR="$tmp/xdg" WGPU_BACKEND=vulkan \
  setsid "$rerun" "${args[@]}" >"$tmp/viewer.log" 2>&1 &
viewer_pid=$!

fail() {
  echo "screenshot: $*; the viewer's log:" >&2
  cat "$tmp/viewer.log" >&2
  exit 1
}
if [ "$shot" = screen ]; then
  echo "== screenshot: $rrd in the Rerun viewer on $display ($size), waiting ${seconds}s"
  for _ in $(seq "$seconds"); do
    if ! kill -0 "$viewer_pid" 2>/dev/null; then
      wait "$viewer_pid" && rc=0 || rc=$?
      viewer_pid=
      fail "the viewer exited (status $rc) after $(($(date +%s) - start))s"
    fi
    sleep 1
  done
  if [ -n "${POINTER:-}" ]; then
    # Hover: the pointer at x,y for a second first (the viewer shows what is under it).
    command -v xdotool >/dev/null || fail "POINTER needs xdotool (apt-get install xdotool)"
    DISPLAY="$display" xdotool mousemove "${POINTER%,*}" "${POINTER#*,}"
    sleep 1
    # CLICK=1: select what is under the pointer (the selection panel shows its components).
    [ -z "${CLICK:-}" ] || DISPLAY="$display" xdotool click 1
    sleep 3
  fi
  xwd -root -silent -display "$display" >"$tmp/screen.xwd"
  "$convert" "xwd:$tmp/screen.xwd" -alpha off "$tmp/full.png"
else
  echo "== screenshot: $rrd in the Rerun viewer on $display ($size), its own screenshot (at most ${seconds}s)"
  for _ in $(seq "$((seconds * 10))"); do
    grep -q 'Screenshot saved' "$tmp/viewer.log" && break
    kill -0 "$viewer_pid" 2>/dev/null || break
    sleep 0.1
  done
  # It saves the file, then panics on quitting ("Failed to take store hub"): the file counts.
  grep -q 'Screenshot saved' "$tmp/viewer.log" && [ -s "$tmp/viewer.png" ] ||
    fail "no screenshot from the viewer after $(($(date +%s) - start))s"
  stop "$viewer_pid"
  viewer_pid=
  "$convert" "$tmp/viewer.png" -alpha off -filter Triangle -resize "${size}!" "$tmp/full.png"
fi

# --- the PNG --------------------------------------------------------------------------------
# A blank screen (the viewer's window never drew) has next to no variation.
spread=$("$convert" "$tmp/full.png" -colorspace gray -format '%[fx:int(1000*standard_deviation)]' info:)
[ "$spread" -ge 5 ] || fail "the screen is blank (the viewer drew nothing)"
if [ "$colors" -gt 0 ]; then
  "$convert" "$tmp/full.png" -dither None -colors "$colors" "PNG8:$tmp/shot.png"
else
  cp "$tmp/full.png" "$tmp/shot.png"
fi
optipng -quiet -o2 -strip all "$tmp/shot.png"
mkdir -p "$(dirname "$out")"
mv "$tmp/shot.png" "$out"
if [ "$shot" = screen ] && grep -qE ' ERROR |panicked' "$tmp/viewer.log"; then
  echo "screenshot: the viewer logged errors:" >&2
  grep -E ' ERROR |panicked' "$tmp/viewer.log" >&2
fi
echo "== screenshot: $out ($size, $(($(stat -c %s "$out") / 1024)) KiB) after $(($(date +%s) - start))s"
