#!/usr/bin/python3
"""Soak: palvold measuring pass after pass as fast as the PLC can trigger and acknowledge, its
resident memory, open descriptors and threads sampled as it goes (docs/reliability.md, "Soak").

palvold plays back a capture the simulator rendered (backend "replay", 120 frame sets a second,
the real-camera path: streams, rings, trigger-time selection), and a pymodbus client triggers,
waits for the result and acknowledges it, so every pass is captured, measured, journaled (with
rotations) and published.

usage: soak.py BUILD_DIR SOURCE_DIR [--passes N] [--every K] [--check]
  --passes  passes to run (default 100000)
  --every   passes between samples (default: passes / 20)
  --check   fail unless, after start-up (the first 10 % of the passes), descriptors and threads
            never change and resident memory grows by at most 1 MiB
A trigger that brings no result within 3 s (a capture left incomplete when the machine is loaded)
is counted and the PLC triggers again; more than 1 % of the passes (at least 10) fails the run.
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
from palvold_harness import SEQ, Palvold, Plc, published, u32  # noqa: E402

RSS_TOLERANCE_KIB = 1024


def sample(pid):
    status = dict(line.split(":", 1) for line in open("/proc/%d/status" % pid) if ":" in line)
    return int(status["VmRSS"].split()[0]), len(os.listdir("/proc/%d/fd" % pid)), int(status["Threads"])


def warnings(d):
    """palvold's warnings and errors, each different one once."""
    seen = []
    for line in d.text().splitlines():
        text = line.split(": ", 1)[-1]
        if ("warning:" in line or "error:" in line) and text not in seen:
            seen.append(text)
    return "\n".join(seen[:10])


def config(work, src, capture_dir):
    cal = os.path.join(work, "calibration.toml")
    shutil.copy(os.path.join(src, "etc", "arch", "paper.toml"), cal)
    path = os.path.join(work, "soak.toml")
    with open(path, "w") as f:
        f.write(f"""[camera]
backend = "replay"
replay_dir = "{capture_dir}"
replay_fps = 120
arch_file = "{src}/etc/arch/paper.toml"

[capture]
ring_frames = 8
window_ms = 25
max_wait_ms = 60

[calibration]
file = "{cal}"

[cycle]
queue_depth = 4
methods = "heightmap"
drift_check_s = 0

[journal]
path = "{os.path.join(work, 'journal.bin')}"
max_bytes = 65536
keep_files = 3

[modbus.tcp]
bind = "127.0.0.1"
port = 0
port_file = "{os.path.join(work, 'port')}"
""")
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("source")
    ap.add_argument("--passes", type=int, default=100000)
    ap.add_argument("--every", type=int, default=0)
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args()
    build, src = os.path.abspath(a.build), os.path.abspath(a.source)
    every = a.every or max(1, a.passes // 20)
    work = tempfile.mkdtemp(prefix="palvol-soak-")
    d = None
    try:
        rec = os.path.join(work, "recorded", "seq-00000001")
        subprocess.run([os.path.join(build, "daemon", "palvol"), "simulate", "--scene", os.path.join(src, "etc", "scenes",
                        "case09.json"), "--seed", "5", "--out", rec], check=True, capture_output=True, timeout=120)
        d = Palvold(build, config(work, src, os.path.dirname(rec)), work)
        plc = Plc(d.wait_running())
        t0 = time.monotonic()
        samples = []
        print("%8s %9s %8s %9s %5s %8s" % ("passes", "seconds", "per s", "RSS KiB", "fds", "threads"))
        seq, lost, n = 0, 0, 0
        while n < a.passes:
            if not plc.trigger():
                raise AssertionError("trigger %d refused" % (n + 1))
            try:
                regs = plc.wait(lambda r: published(r) is not None and u32(r, SEQ) > seq, 3, "result of pass %d" % (n + 1))
            except AssertionError:
                lost += 1  # no result: the log says why (a capture incomplete under load); trigger again
                if lost > max(10, a.passes // 100):
                    raise AssertionError("%d triggers without a result; palvold's warnings:\n%s" % (lost, warnings(d)))
                continue
            n += 1
            seq = u32(regs, SEQ)
            if not plc.ack(seq):
                raise AssertionError("acknowledgement of %d refused" % seq)
            if n % every == 0 or n == a.passes:
                rss, fds, threads = sample(d.proc.pid)
                dt = time.monotonic() - t0
                samples.append((n, rss, fds, threads))
                print("%8d %9.1f %8.1f %9d %5d %8d" % (n, dt, n / dt, rss, fds, threads), flush=True)
        print("soak: %d passes in %.1f s, %d triggers without a result%s" % (n, time.monotonic() - t0, lost,
                                                                          (":\n" + warnings(d)) if lost else ""))
        if a.check:
            base = [s for s in samples if s[0] >= a.passes // 10][0]
            for n, rss, fds, threads in samples:
                if n < base[0]:
                    continue
                # A sample may fall in a rotation or a calibration check (one descriptor open for
                # a moment): one more than after start-up passes, a steady climb does not.
                if not base[2] <= fds <= base[2] + 1 or threads != base[3] or rss > base[1] + RSS_TOLERANCE_KIB:
                    raise AssertionError("pass %d: RSS %d KiB, %d fds, %d threads; after start-up (pass %d): %d KiB, %d, %d" %
                                         (n, rss, fds, threads, base[0], base[1], base[2], base[3]))
            print("soak: flat after start-up: RSS %d -> %d KiB (tolerance %d), fds %d, threads %d" %
                  (base[1], samples[-1][1], RSS_TOLERANCE_KIB, base[2], base[3]))
        plc.close()
    finally:
        if d is not None:
            d.kill(signal.SIGTERM)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
