#!/usr/bin/env bash
# Installs the Debian libraries that partsym's wheels load at import time
# (open3d needs libusb-1.0 and libgomp). Runs apt-get only when one is missing.
# `--real` adds the sources of the real-mesh evaluation set (partsym.datasets.real):
# OpenSCAD (its bundled examples) and assimp's test models. `--viewer` adds
# Chromium, in which tests/report/test_mesh_views.py opens the index.html viewer
# of `partsym detect` headless (the test is skipped without it). `--furniture` adds
# Debian's sweethome3d-furniture, the artist-made models of the furniture dataset
# (partsym.datasets.furniture; about 120 MB). Flags combine.
set -euo pipefail

needed=(libusb-1.0-0 libgomp1)
for flag in "$@"; do
    case "$flag" in
        --real) needed+=(openscad assimp-testmodels) ;;
        --viewer) needed+=(chromium) ;;
        --furniture) needed+=(sweethome3d-furniture) ;;
        *) echo "system-deps: unknown option $flag (known: --real --viewer --furniture)" >&2; exit 2 ;;
    esac
done
missing=()
for pkg in "${needed[@]}"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if ! command -v apt-get >/dev/null 2>&1; then
    echo "system-deps: please install the system libraries: ${missing[*]} (no apt-get here)" >&2
    exit 1
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then sudo="sudo"; else
        echo "system-deps: need root to install ${missing[*]}; run: apt-get install ${missing[*]}" >&2
        exit 1
    fi
fi
echo "system-deps: installing ${missing[*]}" >&2
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
