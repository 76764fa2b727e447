#!/usr/bin/env bash
# Starts Debian's FlightGear 2020.3 without a physical display, for tests and
# headless rigs: Xvfb on a free display, a D-Bus session, a private FG_HOME,
# the light rendering profile, MP ports and the telnet property server.
# Waits until /sim/sceneryloaded and /sim/multiplay/online are true, then
# prints the PIDs it started (shell-assignable lines) and exits 0, leaving
# FlightGear running. Stop exactly those PIDs when done, and remove the
# private home (FlightGear builds a 170 MB navigation cache in it):
#     kill $FGFS_PID $DBUS_PID $XVFB_PID; rm -rf "$FG_HOME"
# On failure it stops what it started, prints the log tail and exits 1.
#
# Why each piece (docs/flightgear-mp.md, checked live on 2020.3.16):
# - fgfs aborts without a session bus (screensaver_control.cxx), so it runs
#   under dbus-run-session;
# - there is no off-screen renderer in 2020.3, so it needs an X server, and
#   on an occupied display number it would silently attach to someone else's;
# - default rendering crawls on 2 cores, so terrain, clouds and shaders are off;
# - FlightGear builds its navigation data cache (a 170 MB SQLite file) in
#   FG_HOME on first start, about 20 s of a core: a copy kept from the first
#   start (--navcache) is put in each fresh FG_HOME, and FlightGear takes it
#   while FG_ROOT's data files are unchanged (it compares their stamps).
set -euo pipefail

usage() {
  cat <<USAGE
usage: $0 [options] [-- extra fgfs arguments]
  --mp-in PORT       FlightGear's MP receive port, where aar-hil sends (default 5000; <= 32767)
  --mp-out PORT      where FlightGear sends its own MP packets (default 5002; <= 32767)
  --telnet PORT      property server port (default 5401)
  --callsign CS      FlightGear's own callsign (default FGHIL)
  --lat DEG --lon DEG --alt-ft FT --heading DEG   own-aircraft start (default 63.5 -22.0 13123 90)
  --geometry WxH     window size (default 320x240)
  --models           draw aircraft models (the light profile hides them)
  --fps N            frame-rate cap (default 20)
  --log FILE         FlightGear's log (default: a file in the private FG_HOME)
  --timeout S        seconds to wait for readiness (default 300)
  --display N        use this X display number instead of searching for a free one
  --navcache FILE    where the navigation data cache is kept between starts
                     (default \${XDG_CACHE_HOME:-~/.cache}/aar-hil/fgfs-navdata.cache; "" for none)
USAGE
}

mp_in=5000 mp_out=5002 telnet=5401 callsign=FGHIL
lat=63.5 lon=-22.0 alt_ft=13123 heading=90 geometry=320x240 models=false fps=20
log="" timeout=300 display=""
navcache=${XDG_CACHE_HOME:-$HOME/.cache}/aar-hil/fgfs-navdata.cache
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --mp-in) mp_in=$2; shift 2 ;;
    --mp-out) mp_out=$2; shift 2 ;;
    --telnet) telnet=$2; shift 2 ;;
    --callsign) callsign=$2; shift 2 ;;
    --lat) lat=$2; shift 2 ;;
    --lon) lon=$2; shift 2 ;;
    --alt-ft) alt_ft=$2; shift 2 ;;
    --heading) heading=$2; shift 2 ;;
    --geometry) geometry=$2; shift 2 ;;
    --models) models=true; shift ;;
    --fps) fps=$2; shift 2 ;;
    --log) log=$2; shift 2 ;;
    --timeout) timeout=$2; shift 2 ;;
    --display) display=$2; shift 2 ;;
    --navcache) navcache=$2; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    --) shift; extra=("$@"); break ;;
    *) echo "$0: unknown option $1" >&2; usage >&2; exit 2 ;;
  esac
done

for p in "$mp_in" "$mp_out"; do
  if ! [[ "$p" =~ ^[0-9]+$ ]] || [ "$p" -lt 1 ] || [ "$p" -gt 32767 ]; then
    echo "$0: MP port $p must be 1..32767 (FlightGear stores ports in a short)" >&2
    exit 2
  fi
done

fgfs=${FGFS:-/usr/games/fgfs}
fg_root=${FG_ROOT:-/usr/share/games/flightgear}
for tool in "$fgfs" Xvfb dbus-run-session; do
  command -v "$tool" >/dev/null || { echo "$0: $tool not found (apt-get install flightgear xvfb dbus-daemon libgl1-mesa-dri)" >&2; exit 1; }
done

# A display number nobody uses: no lock file and no socket.
if [ -z "$display" ]; then
  for n in $(seq 100 299); do
    if [ ! -e "/tmp/.X$n-lock" ] && [ ! -e "/tmp/.X11-unix/X$n" ]; then display=$n; break; fi
  done
  [ -n "$display" ] || { echo "$0: no free X display in :100..:299" >&2; exit 1; }
fi

fg_home=$(mktemp -d "${TMPDIR:-/tmp}/aar-hil-fghome.XXXXXX")
[ -n "$log" ] || log="$fg_home/fgfs.log"
# FlightGear 2020.3's cache file name in FG_HOME.
fg_navcache="$fg_home/navdata_2020_3.cache"
if [ -n "$navcache" ] && [ -f "$navcache" ]; then
  cp "$navcache" "$fg_navcache" || true
fi
xvfb_pid="" dbus_pid="" fgfs_pid=""

cleanup_on_failure() {
  for pid in $fgfs_pid $dbus_pid $xvfb_pid; do kill "$pid" 2>/dev/null || true; done
  echo "---- last lines of $log ----" >&2
  tail -n 30 "$log" >&2 2>/dev/null || true
}
fail() { echo "$0: $*" >&2; cleanup_on_failure; exit 1; }

setsid Xvfb ":$display" -screen 0 "${geometry%x*}x${geometry#*x}x24" -nolisten tcp -noreset >"$fg_home/xvfb.log" 2>&1 &
xvfb_pid=$!
for _ in $(seq 50); do [ -e "/tmp/.X11-unix/X$display" ] && break; sleep 0.1; done
[ -e "/tmp/.X11-unix/X$display" ] || fail "Xvfb did not start on :$display"

draw_models=$models
DISPLAY=":$display" FG_HOME="$fg_home" setsid dbus-run-session -- "$fgfs" \
  --fg-root="$fg_root" --aircraft=ufo --fdm=null \
  --lat="$lat" --lon="$lon" --altitude="$alt_ft" --heading="$heading" --in-air \
  --timeofday=noon --geometry="$geometry" --disable-gui --disable-sound --disable-terrasync \
  --disable-splash-screen --disable-real-weather-fetch --disable-ai-traffic \
  --disable-clouds --disable-clouds3d --fog-fastest --disable-random-objects \
  --disable-random-vegetation --max-fps="$fps" \
  --prop:/sim/rendering/draw-mask/terrain=false \
  --prop:/sim/rendering/draw-mask/models="$draw_models" \
  --prop:/sim/rendering/draw-mask/clouds=false \
  --prop:/sim/rendering/shaders/quality-level=0 \
  --telnet=socket,bi,10,127.0.0.1,"$telnet",tcp --callsign="$callsign" \
  --multiplay=in,10,127.0.0.1,"$mp_in" --multiplay=out,10,127.0.0.1,"$mp_out" \
  --log-level=info "${extra[@]}" >"$log" 2>&1 &
dbus_pid=$!

# fgfs is a child of dbus-run-session; name it so a caller can stop it alone.
for _ in $(seq 100); do
  fgfs_pid=$(pgrep -P "$dbus_pid" -x fgfs || true)
  [ -n "$fgfs_pid" ] && break
  kill -0 "$dbus_pid" 2>/dev/null || fail "dbus-run-session/fgfs exited at start"
  sleep 0.1
done
[ -n "$fgfs_pid" ] || fail "fgfs did not start under dbus-run-session"

# One property read over telnet; empty while the server does not answer.
# (No "quit": fgfs closes on it before flushing the reply.)
get_prop() {
  local reply
  reply=$( {
    exec 3<>"/dev/tcp/127.0.0.1/$telnet" || exit 0
    printf 'data\r\nget %s\r\n' "$1" >&3
    IFS= read -r -t 5 r <&3 && printf '%s' "$r"
  } 2>/dev/null ) || true
  printf '%s' "${reply%$'\r'}"
}

deadline=$(( $(date +%s) + timeout ))
while :; do
  kill -0 "$fgfs_pid" 2>/dev/null || fail "fgfs exited before it was ready"
  [ "$(date +%s)" -lt "$deadline" ] || fail "not ready after ${timeout}s"
  if [ "$(get_prop /sim/sceneryloaded)" = true ] && [ "$(get_prop /sim/multiplay/online)" = true ]; then
    break
  fi
  sleep 2
done

# Keep the cache FlightGear built (or rebuilt) for the next start. FlightGear
# still has it open, so the copy is kept only if no write was under way
# (SQLite's journal absent, the file unchanged) from before to after it; it
# is renamed into place, so a concurrent start never reads half a file.
if [ -n "$navcache" ] && [ -f "$fg_navcache" ] && grep -q "cache rebuild took" "$log" 2>/dev/null; then
  quiet() { [ ! -e "$fg_navcache-journal" ] && [ ! -e "$fg_navcache-wal" ]; }
  stamp=$(stat -c '%y %s' "$fg_navcache")
  if quiet && mkdir -p "$(dirname "$navcache")" && cp "$fg_navcache" "$navcache.$$" 2>/dev/null \
    && quiet && [ "$(stat -c '%y %s' "$fg_navcache")" = "$stamp" ]; then
    mv -f "$navcache.$$" "$navcache"
  else
    rm -f "$navcache.$$"
    echo "$0: the navigation cache was not kept at $navcache (FlightGear was writing it, or no room)" >&2
  fi
fi

echo "FGFS_PID=$fgfs_pid"
echo "DBUS_PID=$dbus_pid"
echo "XVFB_PID=$xvfb_pid"
echo "DISPLAY=:$display"
echo "FG_HOME=$fg_home"
echo "FG_LOG=$log"
