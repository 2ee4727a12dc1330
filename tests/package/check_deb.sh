#!/usr/bin/env bash
# The Debian package as an installer sees it: builds it with cpack from this build tree, checks its
# name, its contents (dpkg-deb -c) and its control files (conffiles, maintainer scripts), unpacks
# it into a scratch root and runs its postinst there with adduser, getent, systemctl, udevadm,
# mkdir, chmod and chown stubbed, so the checks see what the script would do to a real system
# without doing it; then installs, upgrades and purges it with dpkg --root in a scratch root.
#   check_deb.sh BUILD_DIR [DEB_ARCH]   (default: the host's)
set -euo pipefail
build="$1"
arch="${2:-$(dpkg --print-architecture)}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "check_deb: $*" >&2; exit 1; }

cpack --config "$build/CPackConfig.cmake" -G DEB -B "$work/out" > "$work/cpack.log" 2>&1 || { cat "$work/cpack.log"; fail "cpack failed"; }
version=$(sed -n 's/^set(CPACK_PACKAGE_VERSION "\(.*\)")$/\1/p' "$build/CPackConfig.cmake")
deb="$work/out/palvol_${version}_${arch}.deb"
[ -f "$deb" ] || { ls "$work/out"; fail "expected $(basename "$deb")"; }

# Contents.
dpkg-deb -c "$deb" | awk '{print $NF}' > "$work/contents"
for f in ./usr/bin/palvol ./etc/palvol/arch/paper.toml ./etc/palvol/scenes/case01.json \
         ./usr/lib/sysusers.d/palvol.conf ./usr/share/doc/palvol/README.md ./usr/share/doc/palvol/building.md; do
  grep -qx "$f" "$work/contents" || fail "package lacks $f"
done
# The daemon's files are in the package exactly when they are in the tree.
src=$(sed -n 's/^CMAKE_HOME_DIRECTORY:INTERNAL=//p' "$build/CMakeCache.txt")
if [ -f "$src/etc/palvold.service" ]; then
  grep -qx ./lib/systemd/system/palvold.service "$work/contents" || fail "etc/palvold.service not packaged"
fi
for f in "$src"/etc/palvold.service.d/*.conf; do
  [ -f "$f" ] || continue
  grep -qx "./usr/share/doc/palvol/palvold.service.d/$(basename "$f")" "$work/contents" || fail "$f not packaged as an example"
done
dpkg-deb -f "$deb" Architecture | grep -qx "$arch" || fail "Architecture is not $arch"
dpkg-deb -f "$deb" Depends | grep -q adduser || fail "Depends lacks adduser (postinst uses it)"

# Control files: every /etc file is a conffile, so an upgrade keeps the site's edits.
dpkg-deb -e "$deb" "$work/control"
for f in $(grep '^\./etc/.*[^/]$' "$work/contents" | sed 's/^\.//'); do
  grep -qx "$f" "$work/control/conffiles" || fail "$f is not a conffile"
done
for s in postinst prerm postrm; do
  [ -x "$work/control/$s" ] || fail "$s missing or not executable"
  sh -n "$work/control/$s" || fail "$s: syntax error"
done

# Unpacked into a scratch root: the binary is there and runs (host architecture only).
dpkg-deb -x "$deb" "$work/root"
[ -x "$work/root/usr/bin/palvol" ] || fail "usr/bin/palvol not executable"
if [ "$arch" = "$(dpkg --print-architecture)" ]; then
  "$work/root/usr/bin/palvol" --help 2> /dev/null || fail "palvol --help failed"
fi

# postinst with the system stubbed: each stub logs its arguments; getent finds nobody the first
# time (a fresh box) and the groups video/plugdev/dialout, which the user must not join (the udev
# rules give group palvol its devices).
mkdir -p "$work/stub"
for c in adduser systemctl udevadm chown chmod mkdir; do
  printf '#!/bin/sh\necho "%s $*" >> "%s/calls"\n' "$c" "$work" > "$work/stub/$c"
done
cat > "$work/stub/getent" <<STUB
#!/bin/sh
echo "getent \$*" >> "$work/calls"
case "\$1 \$2" in
  "passwd palvol") [ -f "$work/user-exists" ] ;;
  "group video"|"group plugdev"|"group dialout") echo "\$2:x:44:" ;;
  *) exit 2 ;;
esac
STUB
chmod +x "$work/stub/"*
PATH="$work/stub:/usr/bin:/bin" sh "$work/control/postinst" configure
grep -q '^adduser --system --group --home /var/lib/palvol .*palvol$' "$work/calls" || { cat "$work/calls"; fail "postinst did not make the system user"; }
if grep -q '^adduser palvol ' "$work/calls"; then fail "postinst added palvol to a group: $(grep '^adduser palvol ' "$work/calls")"; fi
grep -q '^chown palvol:palvol /var/lib/palvol$' "$work/calls" || fail "postinst did not give /var/lib/palvol to palvol"
# Run again as on an upgrade: the user exists, so it is not made twice.
: > "$work/calls"
touch "$work/user-exists"
PATH="$work/stub:/usr/bin:/bin" sh "$work/control/postinst" configure 0.0.9
if grep -q -- '--system' "$work/calls"; then fail "postinst made the user again on upgrade"; fi
# Other maintainer-script arguments do nothing.
: > "$work/calls"
PATH="$work/stub:/usr/bin:/bin" sh "$work/control/postinst" abort-upgrade
[ ! -s "$work/calls" ] || fail "postinst abort-upgrade did something: $(cat "$work/calls")"

# A real install and upgrade by dpkg into a scratch root (its own admin dir), the maintainer scripts
# run outside a chroot against the same stubs: a site's edit of a conffile survives the upgrade.
root="$work/dpkgroot"
mkdir -p "$root/var/lib/dpkg/info" "$root/var/lib/dpkg/updates"
touch "$root/var/lib/dpkg/status" "$root/var/lib/dpkg/available"
rm -f "$work/user-exists"
sdpkg() {
  PATH="$work/stub:/usr/sbin:/usr/bin:/sbin:/bin" dpkg --root="$root" --log=/dev/null --force-script-chrootless \
    --force-not-root --force-depends --force-architecture --force-confold --force-confdef "$@" < /dev/null
}
sdpkg -i "$deb" > "$work/dpkg1.log" 2>&1 || { cat "$work/dpkg1.log"; fail "dpkg -i into a scratch root failed"; }
[ -x "$root/usr/bin/palvol" ] || fail "dpkg -i did not install usr/bin/palvol"
echo "# site calibration" >> "$root/etc/palvol/arch/paper.toml"
# The next version: the same files, the version bumped.
dpkg-deb -R "$deb" "$work/next"
sed -i "s/^Version: .*/Version: ${version}+check1/" "$work/next/DEBIAN/control"
dpkg-deb -b "$work/next" "$work/next.deb" > /dev/null
: > "$work/calls"
touch "$work/user-exists"
sdpkg -i "$work/next.deb" > "$work/dpkg2.log" 2>&1 || { cat "$work/dpkg2.log"; fail "upgrade in the scratch root failed"; }
dpkg-query --admindir="$root/var/lib/dpkg" -W -f='${Version}' palvol | grep -qx "${version}+check1" || fail "upgrade not recorded"
grep -qx "# site calibration" "$root/etc/palvol/arch/paper.toml" || fail "the upgrade replaced the site's edited conffile"
if grep -q -- '--system' "$work/calls"; then fail "the upgrade's postinst made the user again"; fi
sdpkg --purge palvol > "$work/dpkg3.log" 2>&1 || { cat "$work/dpkg3.log"; fail "purge in the scratch root failed"; }
[ ! -e "$root/usr/bin/palvol" ] || fail "purge left usr/bin/palvol"

echo "check_deb: $(basename "$deb"): $(wc -l < "$work/contents") entries, $(wc -l < "$work/control/conffiles") conffiles, maintainer scripts OK"
