#!/usr/bin/env bash
# etc/palvold.service as systemd parses it: systemd-analyze verify reports unknown or misspelt
# directives and bad values. The binary path is pointed at the build so that check passes too.
# systemd-analyze security --offline rates the sandbox: the unit must stay at exposure 1.5 or less,
# and with the shipped drop-ins (etc/palvold.service.d/) it must verify too.
set -euo pipefail
palvold="$1"
src="$2"
if ! command -v systemd-analyze > /dev/null; then echo "systemd-analyze not installed: skipped"; exit 0; fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed "s|/usr/bin/palvold|$palvold|g" "$src/etc/palvold.service" > "$work/palvold.service"
out=$(systemd-analyze verify "$work/palvold.service" 2>&1) || { echo "$out"; exit 1; }
if [ -n "$out" ]; then echo "$out"; exit 1; fi
score() { systemd-analyze security --offline=true "$@" 2>&1 | sed -n 's/^→ Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p'; }
exposure=$(score "$work/palvold.service")
[ -n "$exposure" ] || { systemd-analyze security --offline=true "$work/palvold.service"; exit 1; }
if ! systemd-analyze security --offline=true --threshold=15 "$work/palvold.service" > /dev/null 2>&1; then
  systemd-analyze security --offline=true "$work/palvold.service" | grep '✗'
  echo "palvold.service: exposure $exposure, above 1.5"
  exit 1
fi
# The drop-ins a site may add: each must still verify.
mkdir "$work/palvold.service.d"
cp "$src"/etc/palvold.service.d/*.conf "$work/palvold.service.d/"
out=$(systemd-analyze verify "$work/palvold.service" 2>&1) || { echo "$out"; exit 1; }
if [ -n "$out" ]; then echo "$out"; exit 1; fi
with_dropins=$(score "$work/palvold.service")
grep -q '^Type=notify$' "$work/palvold.service" && grep -q '^WatchdogSec=' "$work/palvold.service" \
  && grep -q '^ProtectSystem=strict$' "$work/palvold.service" && grep -q '^User=palvol$' "$work/palvold.service"
echo "palvold.service: verified; exposure $exposure (with the drop-ins in etc/palvold.service.d: $with_dropins)"
