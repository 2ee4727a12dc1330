#!/usr/bin/python3
"""The README's run command: the whole appliance on the simulated arch, driven by a PLC stand-in.

Starts palvold with etc/palvol-sim.toml (passes on trigger only, Modbus TCP on a free loopback
port, journal in a scratch directory), then for each pass does what a line PLC does over Modbus
(docs/modbus.md): write the software trigger, wait for "result available", read the result, and
acknowledge its sequence number. Prints, per pass, the volume and L x W x H the PLC read and the
error against the scene's ground truth (from palvold's log line for that sequence number).

usage: plc_demo.py PALVOLD CONFIG [--passes N]
"""
import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

from pymodbus.client import ModbusTcpClient

STATUS_RESULT_AVAILABLE = 0x0040
STATUS_FAULT = 0x0008


def scratch_config(config_path, work):
    """The shipped config with paths made absolute, passes on trigger only, a free port."""
    text = open(config_path).read()
    base = os.path.dirname(os.path.abspath(config_path))
    replacements = [
        (r'^arch_file = "([^"]+)"', lambda m: 'arch_file = "%s"' % os.path.join(base, m.group(1))),
        (r'^scenes_dir = "([^"]+)"', lambda m: 'scenes_dir = "%s"' % os.path.join(base, m.group(1))),
        (r'^file = "([^"]+)"', lambda m: 'file = "%s"' % os.path.join(base, m.group(1))),
        (r'^pass_interval_s = .*$', lambda m: "pass_interval_s = 0.0"),
        (r'^path = "[^"]+"', lambda m: 'path = "%s"' % os.path.join(work, "journal.bin")),
        (r'^dir = "[^"]+"', lambda m: 'dir = "%s"' % os.path.join(work, "evidence")),
        (r'^port = \d+.*$', lambda m: 'port = 0\nport_file = "%s"' % os.path.join(work, "port")),
    ]
    for pattern, repl in replacements:
        text, n = re.subn(pattern, repl, text, count=1, flags=re.M)
        if n != 1:
            sys.exit("plc_demo: %s: expected a line matching %s" % (config_path, pattern))
    path = os.path.join(work, "palvol-sim.toml")
    open(path, "w").write(text)
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("palvold")
    ap.add_argument("config")
    ap.add_argument("--passes", type=int, default=6)
    args = ap.parse_args()

    work = tempfile.mkdtemp(prefix="palvol-demo-")
    config = scratch_config(args.config, work)
    daemon = subprocess.Popen([args.palvold, "--config", config], stderr=subprocess.PIPE, text=True)
    log = {}  # sequence number -> the daemon's result line
    lock = threading.Lock()

    def read_log():
        for line in daemon.stderr:
            m = re.search(r"result seq=(\d+)", line)
            if m:
                with lock:
                    log[int(m.group(1))] = line

    threading.Thread(target=read_log, daemon=True).start()
    port_file = os.path.join(work, "port")
    deadline = time.monotonic() + 30
    while not os.path.exists(port_file):
        if daemon.poll() is not None or time.monotonic() > deadline:
            sys.exit("plc_demo: palvold did not start (exit %s)" % daemon.poll())
        time.sleep(0.05)
    port = int(open(port_file).read())
    client = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    if not client.connect():
        sys.exit("plc_demo: cannot connect to palvold on 127.0.0.1:%d" % port)

    print("palvold on the simulated arch (%s), Modbus TCP 127.0.0.1:%d; a PLC stand-in triggers %d passes"
          % (args.config, port, args.passes))
    print("%-4s %-6s %-24s %10s %18s | %10s %18s | %8s %6s %6s %6s | %s" % (
        "pass", "seq", "scene", "volume m3", "L x W x H mm", "true m3", "true L x W x H", "vol err%",
        "dL mm", "dW mm", "dH mm", "valid"))
    errors = []
    try:
        for n in range(1, args.passes + 1):
            client.write_register(0, 1, slave=1)  # command 1: software trigger
            deadline = time.monotonic() + 20
            while True:
                regs = client.read_input_registers(0, 23, slave=1).registers
                if regs[0] & STATUS_RESULT_AVAILABLE:
                    break
                if regs[0] & STATUS_FAULT:
                    sys.exit("plc_demo: palvold reports fault %d" % regs[1])
                if time.monotonic() > deadline:
                    sys.exit("plc_demo: no result within 20 s")
                time.sleep(0.02)
            seq = regs[4] << 16 | regs[5]
            volume_m3 = (regs[6] << 16 | regs[7]) / 1e6
            L, W, H, valid = regs[8], regs[9], regs[10], regs[11]
            while True:
                with lock:
                    line = log.get(seq)
                if line or time.monotonic() > deadline:
                    break
                time.sleep(0.01)
            truth = dict(re.findall(r"(truth_\w+)=([\d.]+)", line or ""))
            scene = re.search(r"scene=(\S+)", line or "")
            scene = os.path.basename(scene.group(1)) if scene else "?"
            tv = float(truth.get("truth_volume_cm3", "nan")) / 1e6
            tl, tw, th = (float(truth.get(k, "nan")) for k in ("truth_L", "truth_W", "truth_H"))
            err = (volume_m3 - tv) / tv * 100.0
            errors.append(abs(err))
            print("%-4d %-6d %-24s %10.4f %18s | %10.4f %18s | %+8.2f %+6.0f %+6.0f %+6.0f | %s" % (
                n, seq, scene, volume_m3, "%d x %d x %d" % (L, W, H), tv, "%.0f x %.0f x %.0f" % (tl, tw, th),
                err, L - tl, W - tw, H - th, "yes" if valid else "NO"))
            client.write_registers(1, [seq >> 16, seq & 0xFFFF], slave=1)  # acknowledge
            # A write takes effect at the daemon's next turn: wait until registers 21-22 show it.
            while time.monotonic() < deadline:
                r = client.read_input_registers(0, 23, slave=1)
                if not r.isError() and (r.registers[21] << 16 | r.registers[22]) >= seq:
                    break
                time.sleep(0.01)
    finally:
        client.close()
        daemon.send_signal(signal.SIGTERM)
        daemon.wait(timeout=10)
    print("mean |volume error| %.2f %% over %d passes; palvold stopped cleanly (exit %d)"
          % (sum(errors) / len(errors), len(errors), daemon.returncode))
    return 0 if daemon.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
