#!/usr/bin/env bash
# Installs what tests/browser/ needs: Debian's chromium, nodejs and npm (only
# the ones missing), then the pinned npm packages of tests/browser/
# (package-lock.json) with `npm ci`. Idempotent; needs root or sudo for apt.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" != 0 ]; then
  if command -v sudo >/dev/null 2>&1; then
    SUDO="sudo"
  fi
fi
export DEBIAN_FRONTEND=noninteractive

missing=()
[ -x /usr/bin/chromium ] || missing+=(chromium)
command -v node >/dev/null 2>&1 || missing+=(nodejs)
command -v npm >/dev/null 2>&1 || missing+=(npm)

if [ "${#missing[@]}" -gt 0 ]; then
  echo "install-browser-deps: installing ${missing[*]}"
  $SUDO apt-get update
  $SUDO apt-get install -y "${missing[@]}"
else
  echo "install-browser-deps: chromium, node and npm already present"
fi

cd tests/browser
# npm ci removes and reinstalls node_modules; skip it when the installed tree
# already matches the lockfile (npm writes node_modules/.package-lock.json).
if [ -f node_modules/.package-lock.json ] &&
   cmp -s <(node -e 'const l=require("./package-lock.json");console.log(JSON.stringify(Object.fromEntries(Object.entries(l.packages).filter(([k])=>k).map(([k,v])=>[k,v.version]))))') \
          <(node -e 'const l=require("./node_modules/.package-lock.json");console.log(JSON.stringify(Object.fromEntries(Object.entries(l.packages).filter(([k])=>k).map(([k,v])=>[k,v.version]))))'); then
  echo "install-browser-deps: tests/browser/node_modules matches package-lock.json"
else
  npm ci --no-audit --no-fund
fi
