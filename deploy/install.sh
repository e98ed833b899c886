#!/usr/bin/env bash
# Install gesture-teleop on an edge board (Debian/Ubuntu/Raspberry Pi OS, x86_64 or aarch64).
#
#   sudo deploy/install.sh                  # install to /opt/gesture-teleop, enable the daemon
#   deploy/install.sh --dry-run             # print every step, change nothing
#   deploy/install.sh --root /tmp/stage     # stage into a root folder (image building, tests)
#
# What it does (each step is idempotent; re-running upgrades in place):
#   1. apt: python3-venv and the build deps of systemd-python (skipped with --root/--no-apt)
#   2. a venv at PREFIX/venv with exactly the locked set of uv.lock (the daemon's
#      dependencies + the systemd extra, + sim and can-multicast with --with-sim; anything else in
#      the venv is removed), then gesture-teleop itself without dependencies
#   3. the MediaPipe models into PREFIX/models (fetched from PyPI, sha256-verified),
#      or copied from --models-from DIR and verified; the service itself never fetches
#   3b. with a JDK (javac, jar): PREFIX/share/java/gesture-teleop-lcmtypes.jar for lcm-spy
#   4. /etc/gesture-teleop/daemon.toml (kept if it already exists; the new example goes
#      next to it as daemon.toml.example) and the command key gesture-teleop.key (mode
#      0600, kept if it exists; copy the same file to the robot side)
#   5. the systemd units (PREFIX substituted), daemon-reload, enable gesture-daemon
#      (gesture-sim too with --with-sim)
set -euo pipefail

PREFIX=/opt/gesture-teleop
ROOT=/
SYSCONFDIR=/etc/gesture-teleop
UNITDIR=/etc/systemd/system
DRY_RUN=0
APT=1
ENABLE=1
START=0
WITH_SIM=0
SYSTEMD_PYTHON=1
WHEEL=""
MODELS_FROM=""
PYTHON=${PYTHON:-python3}
SRC=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

usage() {
  sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//'
  cat <<EOF

Options:
  --prefix DIR        install folder (default: $PREFIX)
  --root DIR          stage everything under DIR (like DESTDIR); implies --no-apt, and
                      units are enabled with 'systemctl --root'
  --dry-run           print the steps, change nothing
  --wheel FILE        install this gesture-teleop wheel (default: build one from $SRC)
  --models-from DIR   copy the .task models from DIR instead of fetching them
  --with-sim          also install the sim and can-multicast extras (PyBullet, CAN over UDP
                      multicast) and enable gesture-sim.service
  --no-systemd-python leave out the systemd extra (wheels only, nothing to compile; the
                      daemon then uses its built-in sd_notify and logs to stderr)
  --no-apt            do not install Debian packages
  --no-enable         install the units but do not enable them
  --start             start (restart) gesture-daemon after installing
  --python EXE        the Python to build the venv with (default: python3, >= 3.11)
EOF
}

while [ $# -gt 0 ]; do
  case "$1" in
    --prefix) PREFIX=$2; shift 2 ;;
    --root) ROOT=$2; APT=0; shift 2 ;;
    --dry-run) DRY_RUN=1; shift ;;
    --wheel) WHEEL=$2; shift 2 ;;
    --models-from) MODELS_FROM=$2; shift 2 ;;
    --with-sim) WITH_SIM=1; shift ;;
    --no-systemd-python) SYSTEMD_PYTHON=0; shift ;;
    --no-apt) APT=0; shift ;;
    --no-enable) ENABLE=0; shift ;;
    --start) START=1; shift ;;
    --python) PYTHON=$2; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "install.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done

case "$PREFIX" in /*) ;; *) echo "install.sh: --prefix must be absolute" >&2; exit 2 ;; esac
ROOT=${ROOT%/}
DEST="$ROOT$PREFIX"            # where files land now
ETC="$ROOT$SYSCONFDIR"
UNITS="$ROOT$UNITDIR"

step() { printf '==> %s\n' "$*"; }
run() {
  printf '+ %s\n' "$*"
  if [ "$DRY_RUN" = 0 ]; then "$@"; fi
}

# --- 0. platform -----------------------------------------------------------------------
ARCH=$(uname -m)
case "$ARCH" in x86_64|aarch64) ;; *) echo "install.sh: warning: untested architecture $ARCH" >&2 ;; esac
if [ -r /etc/os-release ]; then
  . /etc/os-release
  case " ${ID:-} ${ID_LIKE:-} " in
    *" debian "*|*" ubuntu "*|*" raspbian "*) ;;
    *) echo "install.sh: warning: untested distribution ${ID:-unknown}" >&2 ;;
  esac
fi
step "gesture-teleop -> $DEST (config $ETC, units $UNITS, $ARCH)"
if [ "$DRY_RUN" = 0 ] && [ "$ROOT" = "" ] && [ "$(id -u)" != 0 ]; then
  echo "install.sh: run as root (or use --root DIR / --dry-run)" >&2
  exit 1
fi

# --- 1. Debian packages ----------------------------------------------------------------
if [ "$APT" = 1 ]; then
  step "Debian packages"
  PKGS="python3-venv python3-dev libsystemd-dev pkg-config gcc iproute2 can-utils"
  MISSING=""
  for p in $PKGS; do dpkg -s "$p" >/dev/null 2>&1 || MISSING="$MISSING $p"; done
  if [ -n "$MISSING" ]; then
    run apt-get update -qq
    run env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $MISSING
  else
    echo "    all present"
  fi
fi

# --- 2. venv ---------------------------------------------------------------------------
step "venv $DEST/venv"
UV=$(command -v uv || true)
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
if [ -z "$UV" ]; then  # a throw-away uv (the sync below keeps only the locked set in the venv)
  run "$PYTHON" -m venv "$WORK/uv"
  run "$WORK/uv/bin/python" -m pip install -q uv
  UV="$WORK/uv/bin/uv"
fi
run mkdir -p "$DEST"
if [ ! -x "$DEST/venv/bin/python" ]; then
  run "$UV" venv -q --python "$PYTHON" "$DEST/venv"
else
  echo "    exists (upgrading in place)"
fi
if [ -z "$WHEEL" ]; then
  run "$UV" build -q --wheel -o "$WORK/dist" "$SRC"
  WHEEL="$WORK/dist/gesture_teleop-*.whl"
fi
# Exactly the locked set (hash-checked, the lock's overrides applied: no GUI OpenCV, no
# sounddevice), then the project itself without dependencies (its metadata names mediapipe's
# own, which the lock overrides).
EXTRAS=""
if [ "$SYSTEMD_PYTHON" = 1 ]; then EXTRAS="$EXTRAS --extra systemd"; fi
if [ "$WITH_SIM" = 1 ]; then EXTRAS="$EXTRAS --extra sim --extra can-multicast"; fi
# shellcheck disable=SC2086  # EXTRAS is a list of flags
run "$UV" export -q --frozen --no-dev --no-emit-project $EXTRAS --project "$SRC" \
  -o "$WORK/requirements.txt"
run "$UV" pip sync -q --require-hashes --python "$DEST/venv/bin/python" "$WORK/requirements.txt"
# shellcheck disable=SC2086  # WHEEL may be a glob
run "$UV" pip install -q --no-deps \
  --python "$DEST/venv/bin/python" $WHEEL
run mkdir -p "$DEST/share/doc"
for doc in deploy/README.md docs/SERVICE.md docs/SECURITY.md; do
  if [ -f "$SRC/$doc" ]; then run install -m 0644 "$SRC/$doc" "$DEST/share/doc/"; fi
done

# --- 3. models -------------------------------------------------------------------------
step "models $DEST/models"
run mkdir -p "$DEST/models"
if [ -n "$MODELS_FROM" ]; then
  for task in "$MODELS_FROM"/*.task; do run install -m 0644 "$task" "$DEST/models/"; done
  run "$DEST/venv/bin/gesture-daemon" models verify --models-dir "$DEST/models"
else
  run "$DEST/venv/bin/gesture-daemon" models fetch --models-dir "$DEST/models"
fi
JAR="$DEST/share/java/gesture-teleop-lcmtypes.jar"
if command -v javac >/dev/null 2>&1 && command -v jar >/dev/null 2>&1; then
  step "lcm-spy types $JAR"
  run "$DEST/venv/bin/gesture-daemon" protocol java-jar "$JAR"
else
  echo "    no JDK: lcm-spy types skipped (later: gesture-daemon protocol java-jar FILE)"
fi
run chmod -R a+rX "$DEST"

# --- 4. config -------------------------------------------------------------------------
step "config $ETC"
run mkdir -p "$ETC"
run install -m 0644 "$SRC/deploy/daemon.toml" "$ETC/daemon.toml.example"
if [ -e "$ETC/daemon.toml" ]; then
  echo "    $ETC/daemon.toml exists: kept (compare with daemon.toml.example)"
else
  run install -m 0644 "$SRC/deploy/daemon.toml" "$ETC/daemon.toml"
fi
if [ ! -e "$ETC/sim.env" ]; then
  run sh -c "printf '%s\n' '# gesture-sim flags (see gesture-sim --help)' \
    'GESTURE_SIM_ARGS=--transport lcm --robot husky_vx300' > '$ETC/sim.env'"
fi
# The command key both units load with LoadCredential= (docs/SECURITY.md).
if [ -e "$ETC/gesture-teleop.key" ]; then
  echo "    $ETC/gesture-teleop.key exists: kept"
else
  run "$DEST/venv/bin/gesture-daemon" keygen "$ETC/gesture-teleop.key"
fi
echo "    the robot side needs the same key: copy $SYSCONFDIR/gesture-teleop.key (mode 0600)"
# Validate the installed config with the installed daemon (exit 2 names a bad key).
run "$DEST/venv/bin/gesture-daemon" --check-config --config "$ETC/daemon.toml"

# --- 5. systemd units ------------------------------------------------------------------
step "systemd units $UNITS"
run mkdir -p "$UNITS"
for unit in gesture-daemon.service gesture-sim.service gesture-router.service; do
  if [ "$DRY_RUN" = 0 ]; then
    sed -e "s#/opt/gesture-teleop#$PREFIX#g" -e "s#/etc/gesture-teleop#$SYSCONFDIR#g" \
      "$SRC/deploy/$unit" > "$WORK/$unit"
  fi
  run install -m 0644 "$WORK/$unit" "$UNITS/$unit"
done
ENABLED="gesture-daemon.service"
if [ "$WITH_SIM" = 1 ]; then ENABLED="$ENABLED gesture-sim.service"; fi
if [ "$ROOT" != "" ]; then
  if [ "$ENABLE" = 1 ]; then run systemctl --root="$ROOT" enable $ENABLED; fi
elif [ -d /run/systemd/system ]; then
  run systemctl daemon-reload
  if [ "$ENABLE" = 1 ]; then run systemctl enable $ENABLED; fi
  if [ "$START" = 1 ]; then run systemctl restart gesture-daemon.service; fi
else
  echo "    systemd is not running: units installed, not enabled"
  if [ "$ENABLE" = 1 ]; then run systemctl enable $ENABLED || true; fi
fi
step "done. Logs: journalctl -u gesture-daemon -f   Status: systemctl status gesture-daemon"
