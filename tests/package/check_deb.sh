#!/usr/bin/env bash
# The two Debian packages as an installer and a Debian maintainer see them: builds them with cpack
# from this build tree, then checks
#   - names, architecture, contents (dpkg-deb -c), conffiles;
#   - Depends against what the installed binaries link: every NEEDED library of every unpacked ELF
#     file (readelf -d) mapped to its package with dpkg -S (the :arm64 multiarch libraries for the
#     arm64 packages) must be in Depends; palvold's Depends has no PCL and no OpenCV;
#   - lintian --fail-on error,warning (the packages' own overrides apply);
#   - the maintainer scripts against stubs that log (adduser, getent, chown, udevadm, systemctl,
#     deb-systemd-helper, deb-systemd-invoke): a fresh install enables and starts the unit, an
#     upgrade try-restarts it and prerm does not stop it then, a removal stops and masks it,
#     a purge removes /var/lib/palvol;
#   - a real install over the one package of 0.1.0, palvol (Breaks/Replaces: the files taken
#     over, the old package removed as apt would), upgrade and purge by dpkg --root in a scratch
#     root with its own admin dir
#     (the scripts run outside a chroot against the same stubs, with DPKG_ROOT set by dpkg, so
#     nothing on the machine changes): a site's edit of /etc/palvol/palvold.toml survives;
#   - the unpacked binaries' --version and --help, and `palvold --check-config` of the shipped
#     default configuration: natively, or under qemu-user (qemu-aarch64) for another architecture.
#   check_deb.sh BUILD_DIR [DEB_ARCH]   (default: the host's)
set -euo pipefail
build="$1"
arch="${2:-$(dpkg --print-architecture)}"
host_arch=$(dpkg --print-architecture)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "check_deb: $*" >&2; exit 1; }
t0=$(date +%s)

cpack --config "$build/CPackConfig.cmake" -G DEB -B "$work/out" > "$work/cpack.log" 2>&1 || { cat "$work/cpack.log"; fail "cpack failed"; }
version=$(sed -n 's/^set(CPACK_PACKAGE_VERSION "\(.*\)")$/\1/p' "$build/CPackConfig.cmake")
daemon="$work/out/palvold_${version}_${arch}.deb"
tools="$work/out/palvol-tools_${version}_${arch}.deb"
for deb in "$daemon" "$tools"; do
  [ -f "$deb" ] || { ls "$work/out"; fail "expected $(basename "$deb")"; }
  dpkg-deb -f "$deb" Architecture | grep -qx "$arch" || fail "$(basename "$deb"): Architecture is not $arch"
done
t_cpack=$(date +%s)

# --- contents -------------------------------------------------------------------------------
src=$(sed -n 's/^CMAKE_HOME_DIRECTORY:INTERNAL=//p' "$build/CMakeCache.txt")
dpkg-deb -c "$daemon" | awk '{print $NF}' > "$work/daemon.contents"
dpkg-deb -c "$tools" | awk '{print $NF}' > "$work/tools.contents"
for f in ./usr/bin/palvold ./lib/systemd/system/palvold.service ./lib/udev/rules.d/70-palvol.rules \
         ./usr/lib/sysusers.d/palvol.conf ./etc/palvol/palvold.toml ./etc/palvol/arch/paper.toml ./etc/palvol/scenes/case01.json ./etc/palvol/examples/box.toml \
         ./usr/share/man/man8/palvold.8.gz ./usr/share/doc/palvold/changelog.gz ./usr/share/doc/palvold/copyright \
         ./usr/share/doc/palvold/config.md ./usr/share/doc/palvold/examples/palvol-site.example.toml; do
  grep -qx "$f" "$work/daemon.contents" || fail "palvold lacks $f"
done
for f in "$src"/etc/palvold.service.d/*.conf; do
  grep -qx "./usr/share/doc/palvold/examples/palvold.service.d/$(basename "$f")" "$work/daemon.contents" || fail "$f not packaged as an example"
done
for f in ./usr/bin/palvol ./usr/share/man/man1/palvol.1.gz ./usr/share/doc/palvol-tools/changelog.gz \
         ./usr/share/doc/palvol-tools/copyright ./usr/share/doc/palvol-tools/README.md ./usr/share/doc/palvol-tools/building.md; do
  grep -qx "$f" "$work/tools.contents" || fail "palvol-tools lacks $f"
done
# Each file in exactly one package: they install side by side.
both=$(comm -12 <(grep -v '/$' "$work/daemon.contents" | sort) <(grep -v '/$' "$work/tools.contents" | sort))
[ -z "$both" ] || fail "files in both packages: $both"
grep -q '^\./usr/bin/palvol$' "$work/daemon.contents" && fail "palvold ships the palvol tool"
grep -q '^\./usr/bin/palvold$' "$work/tools.contents" && fail "palvol-tools ships the daemon"

# Every /etc file is a conffile, so an upgrade keeps the site's edits.
dpkg-deb -e "$daemon" "$work/control"
grep -qx /etc/palvol/palvold.toml "$work/control/conffiles" || fail "/etc/palvol/palvold.toml is not a conffile"
for f in $(grep '^\./etc/.*[^/]$' "$work/daemon.contents" | sed 's/^\.//'); do
  grep -qx "$f" "$work/control/conffiles" || fail "$f is not a conffile"
done
for s in postinst prerm postrm; do
  [ -x "$work/control/$s" ] || fail "$s missing or not executable"
  sh -n "$work/control/$s" || fail "$s: syntax error"
  head -1 "$work/control/$s" | grep -qx '#!/bin/sh' || fail "$s is not a POSIX sh script"
done
if grep -q '^\./etc/' "$work/tools.contents"; then fail "palvol-tools ships files in /etc"; fi

# --- Depends cover what the binaries link ---------------------------------------------------
multiarch=$(dpkg-architecture -a"$arch" -qDEB_HOST_MULTIARCH 2> /dev/null)
dpkg-deb -x "$daemon" "$work/root"
dpkg-deb -x "$tools" "$work/root"
# Every NEEDED library of every ELF file: "package file library", one a line.
for pair in "palvold:$daemon" "palvol-tools:$tools"; do
  for f in $(dpkg-deb -c "${pair#*:}" | awk '{print $NF}' | grep -v '/$'); do
    file -b "$work/root/$f" | grep -q '^ELF' || continue
    readelf -d "$work/root/$f" | sed -n "s|.*(NEEDED).*\[\(.*\)\]|${pair%%:*} $f \1|p"
  done
done > "$work/needed"
# The packages that ship them for $arch, from one dpkg -S over every place a library may be.
for lib in $(awk '{print $3}' "$work/needed" | sort -u); do
  for d in /lib/"$multiarch" /usr/lib/"$multiarch" /lib /usr/lib; do
    if [ -e "$d/$lib" ]; then echo "$d/$lib"; fi
  done
done > "$work/lib-paths"
dpkg -S $(cat "$work/lib-paths") > "$work/lib-owners" 2> /dev/null || true
owner() {  # the package of library $1, without its :arch
  sed -n "s|^\([^:,]*\)\(:$arch\)\?: .*/$1\$|\1|p" "$work/lib-owners" | head -1
}
for pkg in palvold palvol-tools; do
  [ "$pkg" = palvold ] && deb="$daemon" || deb="$tools"
  depends=$(dpkg-deb -f "$deb" Depends)
  echo "check_deb: $pkg Depends: $depends"
  names=$(echo "$depends" | tr ',|' '\n\n' | sed 's/^ *//; s/[ (].*//')  # the package names, one a line
  grep -q "^$pkg " "$work/needed" || fail "$pkg: no linked library found (no ELF file?)"
  while read -r _ f lib; do
    p=$(owner "$lib")
    [ -n "$p" ] || fail "$f links $lib, which no installed $arch package ships"
    echo "$names" | grep -qxF "$p" || fail "$pkg: $f links $lib (package $p), not in Depends: $depends"
  done < <(grep "^$pkg " "$work/needed")
done
dpkg-deb -f "$daemon" Depends | grep -Eq 'libpcl|libopencv' && fail "palvold depends on PCL or OpenCV: $(dpkg-deb -f "$daemon" Depends)"
dpkg-deb -f "$daemon" Depends | grep -Eq '(^|, )adduser(,|$)' || fail "palvold's Depends lacks adduser (postinst uses it)"
dpkg-deb -f "$tools" Recommends | grep -qx palvold || fail "palvol-tools does not recommend palvold"
t_deps=$(date +%s)

# --- lintian --------------------------------------------------------------------------------
for deb in "$daemon" "$tools"; do
  lintian --fail-on error,warning "$deb" > "$work/lintian.log" 2>&1 ||
    { cat "$work/lintian.log"; fail "lintian: $(basename "$deb")"; }
  grep -v '^running with root privileges' "$work/lintian.log" | sed 's/^/check_deb: lintian: /' || true
done
t_lintian=$(date +%s)

# --- the unpacked binaries: natively, or another architecture's under qemu-user when it is there
run=""  # what runs them
if [ "$arch" != "$host_arch" ]; then
  run="qemu-$(dpkg-architecture -a"$arch" -qDEB_HOST_GNU_CPU 2> /dev/null)"
  command -v "$run" > /dev/null || { echo "check_deb: no $run: the $arch binaries are not run"; run=none; }
fi
if [ "$run" != none ]; then
  for b in palvold palvol; do
    $run "$work/root/usr/bin/$b" --version | grep -Eqx "$b $version \(commit [^,]+, [A-Za-z]+, [a-z0-9_]+\)" ||
      fail "$b --version: $($run "$work/root/usr/bin/$b" --version)"
    $run "$work/root/usr/bin/$b" --help > "$work/help" || fail "$b --help failed"
    grep -q usage "$work/help" || fail "$b --help printed no usage on stdout"
  done
fi
# The manual pages are the binaries' --help.
zcat "$work/root/usr/share/man/man8/palvold.8.gz" | grep -q 'check\\-config' || fail "palvold.8 lacks --check-config"
zcat "$work/root/usr/share/man/man1/palvol.1.gz" | grep -q 'journal show' || fail "palvol.1 lacks the journal command"

# --- maintainer scripts against stubs -------------------------------------------------------
# Each stub logs its arguments; getent finds the user once $work/user-exists is there;
# deb-systemd-helper was-enabled is true (a fresh install) until $work/disabled is there.
mkdir -p "$work/stub"
for c in adduser systemctl udevadm chown deb-systemd-invoke; do
  printf '#!/bin/sh\necho "%s $*" >> "%s/calls"\n' "$c" "$work" > "$work/stub/$c"
done
cat > "$work/stub/deb-systemd-helper" <<STUB
#!/bin/sh
echo "deb-systemd-helper \$*" >> "$work/calls"
[ "\$1 \$2" != "--quiet was-enabled" ] || [ ! -f "$work/disabled" ]
STUB
cat > "$work/stub/getent" <<STUB
#!/bin/sh
echo "getent \$*" >> "$work/calls"
[ "\$1 \$2" = "passwd palvol" ] && [ -f "$work/user-exists" ]
STUB
chmod +x "$work/stub/"*
direct="$work/direct"  # DPKG_ROOT of the scripts run by hand: systemd and udev "run" there
mkdir -p "$direct/run/systemd/system" "$direct/run/udev"
script() { : > "$work/calls"; DPKG_ROOT="$direct" PATH="$work/stub:/usr/bin:/bin" sh "$work/control/$1" "${@:2}"; }
called() { grep -qx "$1" "$work/calls" || { cat "$work/calls"; fail "$2"; }; }
not_called() { if grep -q -- "$1" "$work/calls"; then cat "$work/calls"; fail "$2"; fi; }

script postinst configure
called 'adduser --system --group --home /var/lib/palvol --no-create-home --gecos palvol appliance palvol' "postinst did not make the system user"
not_called '^adduser palvol ' "postinst added palvol to a group"
called "chown palvol:palvol $direct/var/lib/palvol" "postinst did not give /var/lib/palvol to palvol"
[ -d "$direct/var/lib/palvol" ] || fail "postinst did not make /var/lib/palvol"
called 'deb-systemd-helper enable palvold.service' "a fresh install did not enable the unit"
called 'deb-systemd-invoke start palvold.service' "a fresh install did not start the unit"
called 'systemctl --system daemon-reload' "postinst did not reload systemd"
called 'udevadm control --reload-rules' "postinst did not reload the udev rules"
# An upgrade: the user exists, the site disabled the unit; the running daemon is restarted, not started.
touch "$work/user-exists" "$work/disabled"
script prerm upgrade "$version+next"
not_called 'deb-systemd-invoke stop' "prerm stopped the daemon on upgrade"
script postinst configure 0.1.0
not_called '--system --group' "postinst made the user again on upgrade"
called 'deb-systemd-invoke try-restart palvold.service' "the upgrade did not try-restart the daemon"
not_called 'deb-systemd-invoke start' "the upgrade started a daemon that was not running"
not_called 'deb-systemd-helper enable' "the upgrade enabled a unit the site had disabled"
script postinst abort-upgrade 0.1.0
[ ! -s "$work/calls" ] || fail "postinst abort-upgrade did something: $(cat "$work/calls")"
# Removal stops and masks; purge removes the site's data and the unit's state.
script prerm remove
called 'deb-systemd-invoke stop palvold.service' "prerm remove did not stop the daemon"
script postrm remove
called 'deb-systemd-helper mask palvold.service' "postrm remove did not mask the unit"
[ -d "$direct/var/lib/palvol" ] || fail "removal (not purge) removed /var/lib/palvol"
script postrm purge
called 'deb-systemd-helper purge palvold.service' "postrm purge did not purge the unit's state"
[ ! -e "$direct/var/lib/palvol" ] || fail "purge left /var/lib/palvol"

# --- dpkg --root: install, upgrade, purge ---------------------------------------------------
root="$work/dpkgroot"
mkdir -p "$root/var/lib/dpkg/info" "$root/var/lib/dpkg/updates" "$root/run/systemd/system"
touch "$root/var/lib/dpkg/status" "$root/var/lib/dpkg/available"
rm -f "$work/user-exists" "$work/disabled"
sdpkg() {
  : > "$work/calls"
  PATH="$work/stub:/usr/sbin:/usr/bin:/sbin:/bin" dpkg --root="$root" --log=/dev/null --force-script-chrootless \
    --force-not-root --force-depends --force-architecture --force-confold --force-confdef "$@" < /dev/null
}
# First the one package of 0.1.0, palvol, as it was: both binaries and /etc/palvol/arch/paper.toml.
old="$work/old"
mkdir -p "$old/DEBIAN" "$old/usr/bin" "$old/etc/palvol/arch"
printf 'Package: palvol\nVersion: 0.1.0\nArchitecture: %s\nMaintainer: palvol maintainers <maintainers@palvol.example.com>\nDescription: 0.1.0\n' \
  "$arch" > "$old/DEBIAN/control"
echo /etc/palvol/arch/paper.toml > "$old/DEBIAN/conffiles"
printf '#!/bin/sh\n' | tee "$old/usr/bin/palvold" > "$old/usr/bin/palvol"
chmod 755 "$old/usr/bin/"*
cp "$work/root/etc/palvol/arch/paper.toml" "$old/etc/palvol/arch/"
dpkg-deb -b "$old" "$work/palvol_0.1.0.deb" > /dev/null
sdpkg -i "$work/palvol_0.1.0.deb" > "$work/dpkg0.log" 2>&1 || { cat "$work/dpkg0.log"; fail "dpkg -i of palvol 0.1.0 failed"; }
for deb in "$daemon" "$tools"; do
  dpkg-deb -f "$deb" Breaks | grep -qx 'palvol (<< 0.2.0~)' || fail "$(basename "$deb") does not break palvol (<< 0.2.0~)"
  dpkg-deb -f "$deb" Replaces | grep -qx 'palvol (<< 0.2.0~)' || fail "$(basename "$deb") does not replace palvol (<< 0.2.0~)"
done
# As apt does it: the new packages unpacked (they take the old one's files: Replaces), the old one
# removed (Breaks), then the new ones configured.
sdpkg --auto-deconfigure --unpack "$daemon" "$tools" > "$work/dpkg1.log" 2>&1 || { cat "$work/dpkg1.log"; fail "dpkg --unpack over palvol 0.1.0 failed"; }
sdpkg --remove palvol >> "$work/dpkg1.log" 2>&1 || { cat "$work/dpkg1.log"; fail "dpkg --remove palvol (0.1.0) failed"; }
sdpkg --configure palvold palvol-tools >> "$work/dpkg1.log" 2>&1 || { cat "$work/dpkg1.log"; fail "dpkg --configure of the new packages failed"; }
for f in /usr/bin/palvold /usr/bin/palvol /etc/palvol/arch/paper.toml; do
  [ -e "$root$f" ] || fail "removing palvol 0.1.0 removed $f, which the new packages took over"
done
dpkg-query --admindir="$root/var/lib/dpkg" -S /usr/bin/palvold | grep -Eqx 'palvold(:[a-z0-9]+)?: /usr/bin/palvold' || fail "palvold does not own /usr/bin/palvold"
[ -x "$root/usr/bin/palvold" ] && [ -x "$root/usr/bin/palvol" ] || fail "dpkg -i did not install both binaries"
called 'deb-systemd-invoke start palvold.service' "dpkg -i: the unit was not started"
# The shipped configuration checked as installed: only the journal's directory, /var/lib/palvol,
# which postinst made, is the scratch root's.
if [ "$run" != none ]; then
  sed 's|^path = "/var/lib/palvol/journal.bin"$|path = "'"$root"'/var/lib/palvol/journal.bin"|' "$root/etc/palvol/palvold.toml" > "$work/check.toml"
  [ "$(diff "$root/etc/palvol/palvold.toml" "$work/check.toml" | grep -c '^>')" = 1 ] || fail "palvold.toml: journal.path is not /var/lib/palvol/journal.bin"
  cp "$work/check.toml" "$root/etc/palvol/check.toml"
  out=$($run "$root/usr/bin/palvold" --check-config "$root/etc/palvol/check.toml") || fail "palvold --check-config of the shipped palvold.toml failed: $out"
  rm "$root/etc/palvol/check.toml"
  echo "check_deb: $out"
  echo "$out" | grep -q 'camera backend "sim": the simulated arch' || fail "--check-config does not say it runs on the simulated arch"
fi
echo "# site edit" >> "$root/etc/palvol/palvold.toml"
echo "journal" > "$root/var/lib/palvol/journal.bin"
# The next version of both: the same files, the version bumped.
for deb in "$daemon" "$tools"; do
  rm -rf "$work/next"
  dpkg-deb -R "$deb" "$work/next"
  sed -i "s/^Version: .*/Version: ${version}+check1/" "$work/next/DEBIAN/control"
  dpkg-deb -b "$work/next" "$work/next-$(basename "$deb")" > /dev/null
done
touch "$work/user-exists"
sdpkg -i "$work/next-"*.deb > "$work/dpkg2.log" 2>&1 || { cat "$work/dpkg2.log"; fail "upgrade in the scratch root failed"; }
dpkg-query --admindir="$root/var/lib/dpkg" -W -f='${Version}' palvold | grep -qx "${version}+check1" || fail "upgrade not recorded"
grep -qx "# site edit" "$root/etc/palvol/palvold.toml" || fail "the upgrade replaced the site's edited palvold.toml"
called 'deb-systemd-invoke try-restart palvold.service' "dpkg upgrade: the daemon was not restarted"
not_called 'deb-systemd-invoke stop' "dpkg upgrade: prerm stopped the daemon"
not_called '--system --group' "dpkg upgrade: the user was made again"
sdpkg --remove palvold > "$work/dpkg3.log" 2>&1 || { cat "$work/dpkg3.log"; fail "remove in the scratch root failed"; }
called 'deb-systemd-invoke stop palvold.service' "dpkg --remove: the daemon was not stopped"
[ -f "$root/var/lib/palvol/journal.bin" ] || fail "dpkg --remove removed the journal (only purge may)"
[ -f "$root/etc/palvol/palvold.toml" ] || fail "dpkg --remove removed the conffile (only purge may)"
sdpkg --purge palvold palvol-tools > "$work/dpkg4.log" 2>&1 || { cat "$work/dpkg4.log"; fail "purge in the scratch root failed"; }
for f in usr/bin/palvold usr/bin/palvol etc/palvol/palvold.toml var/lib/palvol; do
  [ ! -e "$root/$f" ] || fail "purge left /$f"
done
t_end=$(date +%s)

echo "check_deb: $(basename "$daemon") ($(wc -l < "$work/daemon.contents") entries, $(wc -l < "$work/control/conffiles") conffiles)," \
  "$(basename "$tools") ($(wc -l < "$work/tools.contents") entries): OK in $((t_end - t0)) s" \
  "(cpack $((t_cpack - t0)), depends $((t_deps - t_cpack)), lintian $((t_lintian - t_deps)), the rest $((t_end - t_lintian)))"
