#!/usr/bin/env bash
# The command line as a Unix user and an integrator expect it (docs/cli.md): every command's
# --help on stdout with exit 0, usage errors on stderr with exit 2, --version in its one format
# with the project's version, bad input refused with exit 2 naming the file before any work, and
# progress lines when not on a terminal.
#   cli_contract.sh PALVOL PALVOLD SOURCE_DIR BUILD_DIR
set -euo pipefail
palvol="$1"
palvold="$2"
src="$3"
build="$4"
work=$(mktemp -d)
daemon_pid=
trap '[ -n "$daemon_pid" ] && kill "$daemon_pid" 2> /dev/null; rm -rf "$work"' EXIT

die() {
  echo "FAIL: $*"
  for f in "$work"/out "$work"/err; do [ -f "$f" ] && { echo "--- $(basename "$f"):"; head -20 "$f"; }; done
  exit 1
}

# run EXPECTED_STATUS CMD...: runs CMD with stdout in $work/out and stderr in $work/err.
run() {
  local want="$1" rc=0
  shift
  "$@" > "$work/out" 2> "$work/err" || rc=$?
  [ "$rc" -eq "$want" ] || die "$* exited $rc, expected $want"
}

# Every command and subcommand: its usage on stdout, naming it, and nothing on stderr.
commands=("" measure simulate bench "bench accuracy" demo calibrate "calibrate ground" "calibrate extrinsics"
  "calibrate auto" "calibrate check" "calibrate relevel" "calibrate demo" study "study precision"
  "study interference" "study sweep" journal "journal show" "journal export" devices record)
for c in "${commands[@]}"; do
  for h in --help -h; do
    # shellcheck disable=SC2086  # the subcommand's words are meant to split
    run 0 "$palvol" $c $h
    [ ! -s "$work/err" ] || die "palvol $c $h wrote to stderr"
    grep -q "^usage: palvol $c" "$work/out" || die "palvol $c $h: no \"usage: palvol $c\" line on stdout"
  done
done
# --help wins over anything else on the line.
run 0 "$palvol" measure /nonexistent --method cubes --help
grep -q "^usage: palvol measure" "$work/out" || die "measure ... --help: no usage"
run 0 "$palvold" --help
[ ! -s "$work/err" ] && grep -q "^usage: palvold" "$work/out" || die "palvold --help"

# Usage errors: status 2, the error and the usage on stderr, nothing on stdout.
usage_error() {
  local pattern="$1"
  shift
  run 2 "$@"
  [ ! -s "$work/out" ] || die "$* wrote to stdout"
  grep -q "$pattern" "$work/err" && grep -q "^usage: " "$work/err" || die "$*: expected \"$pattern\" and the usage on stderr"
}
usage_error "no command" "$palvol"
usage_error 'unknown command "frobnicate"' "$palvol" frobnicate
usage_error "unknown option --metod" "$palvol" measure /tmp/c --metod all
usage_error "option --count needs a value" "$palvol" demo --count
usage_error 'unknown subcommand "tilt"' "$palvol" calibrate tilt
usage_error "no subcommand" "$palvol" study
usage_error "unknown option --target" "$palvol" calibrate ground /tmp/c --target box.toml
usage_error "needs --points FILE" "$palvol" calibrate extrinsics /tmp/c
usage_error "export needs --csv" "$palvol" journal export /tmp/j.bin
usage_error 'unknown argument "--frobnicate"' "$palvold" --frobnicate
usage_error "one of --config FILE and --check-config FILE" "$palvold"

# --version: one line, the project's version (CMakeLists.txt's project()), the build's type and
# target processor (CMakeCache.txt).
version=$(sed -n 's/^project(palvol VERSION \([0-9.]*\) .*/\1/p' "$src/CMakeLists.txt")
build_type=$(sed -n 's/^CMAKE_BUILD_TYPE:[A-Z]*=//p' "$build/CMakeCache.txt")
arch=$(uname -m)
[ -n "$version" ] && [ -n "$build_type" ] || die "no version or build type found"
for b in palvol palvold; do
  binary=$palvol
  [ "$b" = palvold ] && binary=$palvold
  run 0 "$binary" --version
  [ "$(wc -l < "$work/out")" -eq 1 ] && [ ! -s "$work/err" ] || die "$b --version: not one line on stdout"
  grep -Eq "^$b ${version//./\\.} \(commit [^ ,]+, $build_type, $arch\)\$" "$work/out" ||
    die "$b --version: \"$(cat "$work/out")\", expected $b $version (commit C, $build_type, $arch)"
done

# Bad input: status 2, one message naming the file and what was wrong, nothing done.
input_error() {
  local pattern="$1"
  shift
  run 2 "$@"
  grep -q -- "$pattern" "$work/err" || die "$*: expected \"$pattern\" on stderr"
  ! grep -q "^usage: " "$work/err" || die "$*: bad input is not a usage error"
}
"$palvol" simulate --scene "$src/etc/scenes/case09.json" --seed 1 --out "$work/c" > /dev/null
input_error "$work/none.bin: no such file" "$palvol" journal show "$work/none.bin"
input_error "$work: not a file" "$palvol" journal show "$work"
input_error "palvol-sim.toml: is not a palvol journal" "$palvol" journal export --csv "$src/etc/palvol-sim.toml"
input_error 'palvol-sim.toml: invalid JSON (byte offset 0)' "$palvol" measure "$work/c" --calibration "$src/etc/palvol-sim.toml"
input_error 'capture.json: not a calibration file (its format is "palvol-capture/1"' \
  "$palvol" measure "$work/c" --calibration "$work/c/capture.json"
input_error 'palvol-calibration/1' "$palvol" calibrate check "$work/c" --calibration "$src/etc/palvol-sim.toml"
input_error "$work/c: is a directory, expected a file" "$palvol" measure "$work/c" --arch "$work/c"
input_error "$work/none.toml: cannot open" "$palvol" demo --arch "$work/none.toml"
input_error 'option --seeds: expected an integer in \[1, 1000\], got "three"' "$palvol" bench accuracy --seeds three
input_error 'option --effects: expected all or none, got "some"' "$palvol" bench accuracy --effects some
input_error "option --scenes: $work/none: no such directory" "$palvol" demo --scenes "$work/none"
input_error "option --plot: $work: is a directory" "$palvol" study sweep --plot "$work"
input_error "option --out: $work/c: is a directory" "$palvol" calibrate ground "$work/c" --out "$work/c"
# An unwritable report directory is refused before measuring: nothing measured, nothing printed.
input_error "option --report: /proc/palvol-report" "$palvol" measure "$work/c" --report /proc/palvol-report
[ ! -s "$work/out" ] || die "measure measured before refusing --report"
input_error "option --out: /proc/palvol-capture" "$palvol" simulate --scene "$src/etc/scenes/case01.json" --out /proc/palvol-capture

# The shipped examples (etc/examples/) are read as the docs use them.
run 0 "$palvol" measure "$work/c" --calibration "$src/etc/examples/calibration.json" --method heightmap
grep -q "heightmap" "$work/out" || die "measure with etc/examples/calibration.json"
rc=0
"$palvol" calibrate auto "$work/c" --target "$src/etc/examples/box.toml" > /dev/null 2> "$work/err" || rc=$?
[ "$rc" -ne 2 ] || die "etc/examples/box.toml refused as a target"
sed -e "s#^replay_dir = \"[^\"]*\"#replay_dir = \"$work/c\"#" -e "s#\"../arch/paper.toml\"#\"$src/etc/arch/paper.toml\"#" \
  -e "s#^file = \"calibration.json\"#file = \"$src/etc/examples/calibration.json\"#" -e "s#^path = .*#path = \"$work/replay.bin\"#" \
  "$src/etc/examples/palvold-replay.toml" > "$work/replay.toml"
run 0 "$palvold" --check-config "$work/replay.toml"
grep -q "configuration OK" "$work/out" || die "etc/examples/palvold-replay.toml on a capture does not check"

# Progress: piped, lines on stderr after the first scene and at the end; on a terminal none.
"$palvol" bench accuracy --random 3 --json 2> "$work/err" | cat > "$work/out"
grep -q "^palvol bench accuracy: 1/3 scenes, .* left$" "$work/err" || die "bench --random 3 piped: no first progress line"
grep -q "^palvol bench accuracy: 3/3 scenes in " "$work/err" || die "bench --random 3 piped: no last progress line"
/usr/bin/python3 -c 'import json, sys; assert json.load(open(sys.argv[1]))["scenes"] == 3' "$work/out" || die "bench JSON"
script -qec "$palvol demo --count 2" /dev/null > "$work/tty.txt"
grep -q "pass" "$work/tty.txt" && ! grep -q "2/2 passes" "$work/tty.txt" || die "demo on a terminal printed progress lines"

# palvold's start line carries its version and build (the simulated arch, any free port).
sed -e "s#^arch_file = \"#arch_file = \"$src/etc/#" -e "s#^scenes_dir = \"#scenes_dir = \"$src/etc/#" \
  -e "s#^file = \"#file = \"$src/etc/#" -e "s#^path = .*#path = \"$work/journal.bin\"#" \
  -e "s#^dir = .*#dir = \"$work/evidence\"#" -e "s#^port = .*#port = 0#" "$src/etc/palvol-sim.toml" > "$work/sim.toml"
"$palvold" --config "$work/sim.toml" 2> "$work/daemon.log" &
daemon_pid=$!
for _ in $(seq 50); do grep -q "configuration $work/sim.toml" "$work/daemon.log" && break; sleep 0.1; done
kill "$daemon_pid"
wait "$daemon_pid" || true
daemon_pid=
grep -Eq "^palvold: daemon: palvold ${version//./\\.} \(commit [^ ,]+, $build_type, $arch\), configuration $work/sim.toml\$" \
  "$work/daemon.log" || { head -3 "$work/daemon.log"; die "palvold's start line has no version"; }
echo "cli contract: ok"
