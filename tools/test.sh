#!/usr/bin/env bash
# Skywriter's tests (README's test command): installs what the observer test
# (launcher/tests/it/observers.rs) needs when it is missing — iceoryx2's Python binding in
# target/observer-venv and its CLI `iox2` (crate iceoryx2-cli, built once by cargo
# install, ~4-5 min on 2 cores) — and the live page's browser (Debian's chromium, for
# launcher/tests/it/view.rs), then runs `cargo test --workspace` (extra arguments are
# passed on). Fails when a test fails.
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== observer tools: iceoryx2's Python binding and CLI (launcher/tests/it/observers.rs)"
# Both pinned to the workspace's iceoryx2 version; installed only when missing.
IOX2_VERSION=0.10.0
VENV=target/observer-venv
py_ok() { "$1" -c "import importlib.metadata as m, iceoryx2; assert m.version('iceoryx2') == '$IOX2_VERSION'" 2>/dev/null; }
if ! py_ok "$VENV/bin/python"; then
  rm -rf "$VENV"
  if python3 -m venv "$VENV"; then
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "iceoryx2==$IOX2_VERSION"
  else
    echo "python3 -m venv failed; installing iceoryx2 into the user site instead" >&2
    rm -rf "$VENV"
    python3 -m pip install --quiet --disable-pip-version-check --user "iceoryx2==$IOX2_VERSION"
  fi
fi
if py_ok "$VENV/bin/python"; then
  SKYWRITER_PYTHON="$PWD/$VENV/bin/python"
else
  SKYWRITER_PYTHON="$(command -v python3)"
fi
py_ok "$SKYWRITER_PYTHON" || { echo "iceoryx2==$IOX2_VERSION is not importable by $SKYWRITER_PYTHON" >&2; exit 1; }
export SKYWRITER_PYTHON
iox2_ok() { [ -x "$1" ] && [ -x "$(dirname "$1")/iox2-service" ] && [ -x "$(dirname "$1")/iox2-node" ] \
  && [ "$("$1" --version 2>/dev/null)" = "iox2 $IOX2_VERSION" ]; }
IOX2="$(command -v iox2 || true)"
if ! iox2_ok "$IOX2"; then
  IOX2="${CARGO_HOME:-$HOME/.cargo}/bin/iox2"
  if ! iox2_ok "$IOX2"; then
    t0=$SECONDS
    cargo install --quiet --locked iceoryx2-cli --version "$IOX2_VERSION"
    echo "installed iceoryx2-cli $IOX2_VERSION in $((SECONDS - t0)) s"
  fi
fi
iox2_ok "$IOX2" || { echo "iox2 $IOX2_VERSION (crate iceoryx2-cli) is not usable at $IOX2" >&2; exit 1; }
export IOX2
echo "python: $SKYWRITER_PYTHON; iox2: $IOX2"

echo "== the live page's browser: Debian's chromium (launcher/tests/it/view.rs)"
CHROMIUM="${SKYWRITER_CHROMIUM:-/usr/bin/chromium}"
if ! [ -x "$CHROMIUM" ]; then
  t0=$SECONDS
  SUDO=(); [ "$(id -u)" = 0 ] || SUDO=(sudo)
  "${SUDO[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${SUDO[@]}" apt-get install -y -qq --no-install-recommends chromium >/dev/null
  echo "installed chromium in $((SECONDS - t0)) s"
fi
[ -x "$CHROMIUM" ] || { echo "chromium is not usable at $CHROMIUM" >&2; exit 1; }
export SKYWRITER_CHROMIUM="$CHROMIUM"
echo "chromium: $("$CHROMIUM" --version 2>/dev/null)"

echo "== network namespaces, private mounts, test certificates: ip, unshare, openssl (relay/tests/hosts.rs)"
if ! command -v ip >/dev/null || ! command -v unshare >/dev/null || ! command -v openssl >/dev/null; then
  SUDO=(); [ "$(id -u)" = 0 ] || SUDO=(sudo)
  "${SUDO[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${SUDO[@]}" apt-get install -y -qq --no-install-recommends iproute2 util-linux openssl >/dev/null
fi
command -v ip >/dev/null && command -v unshare >/dev/null && command -v openssl >/dev/null || { echo "ip, unshare or openssl missing" >&2; exit 1; }

echo "== cargo test --workspace"
cargo test --workspace "$@"
