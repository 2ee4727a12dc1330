#!/usr/bin/env bash
# The palvol tool as a user runs it: simulate a capture, measure it (text and JSON), write a report,
# refuse a broken capture with a message naming the file and field, and run the demo.
set -euo pipefail
palvol="$1"
src="$2"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$palvol" simulate --scene "$src/etc/scenes/case09.json" --seed 3 --out "$work/c"
test -f "$work/c/capture.json" && test -f "$work/c/left.depth.png" && test -f "$work/c/top.intensity.png"

"$palvol" measure "$work/c" --json > "$work/m.json"
/usr/bin/python3 - "$work/m.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
assert m["valid"], m
h = m["methods"]["heightmap"]
t = m["truth"]
err = abs(h["volume_m3"] - t["volume_m3"]) / t["volume_m3"]
assert err < 0.08, (h, t)
assert abs(h["height_mm"] - t["height_mm"]) < 10, (h, t)
print("measure --json: heightmap %.4f m3 vs truth %.4f m3" % (h["volume_m3"], t["volume_m3"]))
PY

"$palvol" measure "$work/c" --report "$work/r" > "$work/report.txt"
for f in left.segmentation.png right.depth-view.png top-view.png; do test -s "$work/r/$f"; done
# Not palvold's evidence: stamped with the capture's name (tEXt chunks are plain bytes), no sequence, and said so.
grep -q "no sequence (not a palvold result)" "$work/report.txt"
grep -aq "palvol:source.c" "$work/r/top-view.png" && ! grep -aq "palvol:sequence" "$work/r/top-view.png"

# A broken manifest: exit code 2 and a message that names the file and the field.
sed -i 's/"fx": [0-9.e+-]*/"fx": -3/' "$work/c/capture.json"
if "$palvol" measure "$work/c" 2> "$work/err.txt"; then echo "broken capture was accepted"; exit 1; fi
grep -q "capture.json" "$work/err.txt" && grep -q "fx" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }

if "$palvol" measure "$work/c" --method cubes 2> "$work/err.txt"; then exit 1; fi
grep -q "voxel, planes, heightmap or all" "$work/err.txt"

# Commissioning (docs/calibration.md): simulated inputs, both methods, the drift check, measure with the file.
"$palvol" calibrate demo --effects none --out "$work/cal" > "$work/demo.txt"
grep -q "pose error" "$work/demo.txt"
"$palvol" calibrate ground "$work/cal/empty/capture" --out "$work/ground.json" | grep -q "top"
"$palvol" calibrate extrinsics "$work/cal/manual/capture" --points "$work/cal/manual/keypoints.txt" --ground "$work/ground.json" --out "$work/cal.json" > /dev/null
grep -q "ground.json" "$work/cal.json"
"$palvol" calibrate auto "$work/cal/auto/capture" --target "$work/cal/auto/target.toml" --out "$work/cal-auto.json" > /dev/null
grep -q '"format": "palvol-calibration/1"' "$work/cal.json"
"$palvol" calibrate check "$work/cal/manual/capture" --calibration "$work/cal.json" --report "$work/chk" > "$work/check.txt"
test -s "$work/chk/fused-top.png" && test -s "$work/chk/fused-side.png"
# Each pair's verdict against the threshold, and the check's.
test "$(grep -c "(threshold 6.0 mm): OK$" "$work/check.txt")" -eq 3 || { cat "$work/check.txt"; exit 1; }
grep -q "^calibration check: PASS" "$work/check.txt"
# Its pictures stamped with the calibration id palvold would record: the file's CRC-32 (Python's zlib).
id=$(/usr/bin/python3 -c "import sys, zlib; print('%08x' % zlib.crc32(open(sys.argv[1], 'rb').read()))" "$work/cal.json")
grep -aq "palvol:calibration_id.$id" "$work/chk/fused-top.png" || { echo "fused-top.png not stamped with $id"; exit 1; }
# The capture's own (perturbed) poses disagree: exit 3, drift reported.
if "$palvol" calibrate check "$work/cal/manual/capture" --max-residual-mm 5 > "$work/check.txt" 2>&1; then echo "drift not caught"; exit 1; fi
grep -q "(threshold 5.0 mm): DRIFT$" "$work/check.txt" && grep -q "^calibration check: FAIL" "$work/check.txt"
"$palvol" simulate --scene "$src/etc/scenes/case01.json" --seed 2 --out "$work/c2" > /dev/null
"$palvol" measure "$work/c2" --calibration "$work/cal-auto.json" > /dev/null || test $? -eq 3
# Refusals: fewer than 3 keypoints; a calibration file with a broken field.
grep -v "^m[3-9] left\|^m1[0-9] left" "$work/cal/manual/keypoints.txt" > "$work/few.txt"
if "$palvol" calibrate extrinsics "$work/cal/manual/capture" --points "$work/few.txt" 2> "$work/err.txt"; then exit 1; fi
grep -q "Arun's SVD needs at least 3" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }
sed -i 's/"ground_plane": \[/"ground_plane": [7, /' "$work/cal.json"
if "$palvol" measure "$work/c2" --calibration "$work/cal.json" 2> "$work/err.txt"; then exit 1; fi
grep -q "cal.json: ground_plane" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }

# A random scene and arch (docs/simulator.md, "Random scenes"): the same seed, the same bytes; the
# drawn arch beside the capture measures it; the bench's JSON has its names.
"$palvol" simulate --random 5 --out "$work/r5" > /dev/null
"$palvol" simulate --random 5 --out "$work/r5b" > /dev/null
diff -r "$work/r5" "$work/r5b"
grep -q '"arch_class"' "$work/r5/capture.json" && grep -q '"expect_valid"' "$work/r5/capture.json"
"$palvol" measure "$work/r5" --arch "$work/r5/arch.toml" > /dev/null || test $? -eq 3
"$palvol" bench accuracy --random 2 --seed 7 --json > "$work/rb.json"
/usr/bin/python3 - "$work/rb.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
assert j["scenes"] == 2 and j["seed"] == 7, j
for m in ("heightmap", "voxel", "planes"):
    for k in ("volume_abs_pct", "length_abs_mm", "width_abs_mm", "height_abs_mm"):
        assert set(j["methods"][m][k]) == {"mean", "p95", "max"}, (m, k)
    assert "false_invalid" in j["methods"][m] and "missed_invalid" in j["methods"][m]
assert j["reported_method"] in ("heightmap", "voxel", "planes") and "by_arch" in j and "worst" in j
# Where the error comes from: every scene valid in truth in one cell, the shares summing to 100 %.
src = j["error_sources"]
assert sum(c["scenes"] for c in src) == j["valid_in_truth"], src
assert abs(sum(c["share_pct"] for c in src) - 100.0) < 1.0 or all(c["volume_abs_pct_max"] == 0 for c in src), src
fits = ("right", "misplaced", "wrong size", "not found")
for c in src:
    assert c["pallet"] in fits and c["deck"] in ("within 10 mm", "10-50 mm off", "over 50 mm off"), c
for w in j["worst"]:
    assert w["pallet_found"] in fits and isinstance(w["deck_error_mm"], (int, float)), w
print("bench accuracy --random: ok")
PY
if "$palvol" simulate --random 5 --scene "$src/etc/scenes/case01.json" --out "$work/x" 2> /dev/null; then exit 1; fi

"$palvol" demo --count 2 | grep -q "valid"
echo "cli smoke: ok"
