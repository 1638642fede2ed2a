#!/usr/bin/env bash
# VisemeLab's two commands on a fresh Debian machine:
#   ./run.sh demo   generate the bundled demo corpus, open the workstation on it
#                   (headless: run the pipeline and write a report)
#   ./run.sh test   run the test suite (offscreen Qt)
# Each sets up what it needs: the Debian libraries Qt needs (when missing) and a venv in .venv.
set -euo pipefail
cd "$(dirname "$0")"

DEB_PACKAGES=(libgl1 libegl1 libxkbcommon0 libxkbcommon-x11-0 libxcb-cursor0 libfontconfig1
              libdbus-1-3 libglib2.0-0 libva2 libva-drm2 libva-x11-2 libvdpau1 libpulse0 espeak-ng)

ensure_debian_packages() {
    command -v dpkg >/dev/null 2>&1 || return 0
    local missing=()
    for p in "${DEB_PACKAGES[@]}"; do
        dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    echo "installing Debian packages: ${missing[*]}" >&2
    local sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >&2
}

# MediaPipe (markerless tracking) without its dependency on the non-headless
# opencv-contrib-python, which would replace the headless cv2; its real runtime deps are in
# pyproject.toml. 0.10.14 (the version grid-s1 was made with) has wheels for Python 3.8-3.12;
# on a newer Python markerless tracking says it is unavailable.
MEDIAPIPE_VERSION=0.10.14
install_mediapipe() {
    if .venv/bin/python -c 'import sys; sys.exit(sys.version_info >= (3, 13))'; then
        .venv/bin/python -m pip install -q --no-deps "mediapipe==$MEDIAPIPE_VERSION"
    else
        echo "note: no mediapipe==$MEDIAPIPE_VERSION wheel for this Python; markerless tracking is unavailable" >&2
    fi
}

ensure_venv() {
    local py="${PYTHON:-python3}"
    if [ ! -x .venv/bin/python ]; then
        echo "creating .venv" >&2
        "$py" -m venv .venv
    fi
    # reinstall only when pyproject.toml changed since the last install
    if [ ! -f .venv/.installed ] || [ pyproject.toml -nt .venv/.installed ]; then
        echo "installing Python packages into .venv (log: .venv/install.log)" >&2
        if ! { .venv/bin/python -m pip install -q --upgrade pip &&
               .venv/bin/python -m pip install -q -e ".[test]" &&
               install_mediapipe; } > .venv/install.log 2>&1; then
            tail -n 30 .venv/install.log >&2
            echo "error: installing the Python packages failed (see .venv/install.log)" >&2
            exit 1
        fi
        touch .venv/.installed
    fi
}

cmd="${1:-demo}"
shift || true
ensure_debian_packages
ensure_venv
case "$cmd" in
    demo)
        exec .venv/bin/visemelab demo-run "$@"
        ;;
    test)
        export QT_QPA_PLATFORM=offscreen
        exec .venv/bin/python -m pytest -q "$@"
        ;;
    *)
        echo "usage: ./run.sh demo|test [args]" >&2
        exit 2
        ;;
esac
