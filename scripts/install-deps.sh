#!/usr/bin/env bash
# Installs everything libdirectlight needs on a fresh Debian 12 machine, as root: the build's
# Debian packages, then the project's Python virtual environment (.venv, ignored by git) holding
# what batch/pyproject.toml names. Idempotent: when everything is already there it prints nothing.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake ninja-build pkg-config git
  libembree-dev libtbb-dev
  libopenimageio-dev openimageio-tools libopencolorio-dev libopenexr-dev
  libglm-dev libceres-dev
  nlohmann-json3-dev libtinyobjloader-dev libtinygltf-dev libstb-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev libboost-dev
  clang-16 libclang-rt-16-dev  # the fuzz preset: libFuzzer, ASan and UBSan runtimes for clang
  python3 python3-venv python3-pip
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if ((${#missing[@]})); then
  if [ "$(id -u)" -ne 0 ]; then
    echo "install-deps.sh: missing Debian packages (${missing[*]}); run this script as root" >&2
    exit 1
  fi
  echo "install-deps.sh: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# The Python environment is rebuilt only when batch/pyproject.toml changes.
stamp=.venv/.pyproject.sha256
want=$(sha256sum batch/pyproject.toml | cut -d' ' -f1)
if [ ! -x .venv/bin/python ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "install-deps.sh: setting up the Python environment in .venv" >&2
  /usr/bin/python3 -m venv .venv
  .venv/bin/python -m pip install -q --disable-pip-version-check -e 'batch[test]'
  echo "$want" > "$stamp"
fi
