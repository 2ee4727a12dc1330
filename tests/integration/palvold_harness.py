"""What the power-cut and fault tests share: palvold on the simulated arch on 127.0.0.1, a pymodbus
client acting as the PLC, and the journal as `palvol journal export --csv` prints it.
Register addresses and meanings: docs/modbus.md."""
import calendar
import csv
import io
import os
import re
import subprocess
import threading
import time

from pymodbus.client import ModbusTcpClient

# The register map (docs/modbus.md), 0-based, and the status word's bits.
STATUS, FAULT, HEARTBEAT, STATE, SEQ, VOLUME, LENGTH, WIDTH, HEIGHT, VALIDITY, REASON, METHOD, COMPUTE, QUEUED, \
    OVERRUNS, TIME, CALIB, LAST_ACKED = 0, 1, 2, 3, 4, 6, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 19, 21
READY, MEASURING, RESULT_VALID, FAULT_BIT, CALIB_OK, PALLET, AVAILABLE, OVERRUN = (1 << i for i in range(8))
N_INPUT = 23
METHODS = {0: "voxel", 1: "planes", 2: "heightmap"}


def wait_log(proc, text, pattern, timeout):
    """The first match of `pattern` in palvold's log (`text()`) within `timeout` s; fails when it
    does not come or palvold exits first."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = re.search(pattern, text())
        if m:
            return m
        if proc.poll() is not None:
            raise AssertionError("palvold exited (%s) before %r:\n%s" % (proc.returncode, pattern, text()))
        time.sleep(0.01)
    raise AssertionError("no %r in palvold's log within %s s:\n%s" % (pattern, timeout, text()))


def u32(regs, at):
    return (regs[at] << 16) | regs[at + 1]


def published(regs):
    """The published result as (sequence, values), values comparable with journal_results(); None if none."""
    if not regs[STATUS] & AVAILABLE:
        return None
    values = (u32(regs, 6), regs[8], regs[9], regs[10], regs[11], regs[13], regs[14], u32(regs, 17), u32(regs, 19))
    return u32(regs, SEQ), values


def write_config(work, src, name, extra="", **over):
    """A palvold configuration for the simulated arch; `over` replaces [camera]/[cycle]/[journal] values."""
    v = dict(scenes="case09.json", interval="0", depth="4", max_bytes="1048576", keep_files="3", seed="3")
    v.update(over)
    cal = os.path.join(work, "calibration.toml")
    if not os.path.exists(cal):
        with open(os.path.join(src, "etc", "arch", "paper.toml")) as f, open(cal, "w") as out:
            out.write(f.read())
    text = f"""[camera]
backend = "sim"
arch_file = "{src}/etc/arch/paper.toml"
scenes_dir = "{src}/etc/scenes"
scenes = "{v['scenes']}"
pass_interval_s = {v['interval']}
seed = {v['seed']}

[calibration]
file = "{cal}"

[cycle]
queue_depth = {v['depth']}
fault_retry_s = 0.2
compute_budget_s = 10
drift_check_s = 0
{extra}
[journal]
path = "{os.path.join(work, 'journal.bin')}"
max_bytes = {v['max_bytes']}
keep_files = {v['keep_files']}

[modbus]
byte_timeout_s = 0.2

[modbus.tcp]
bind = "127.0.0.1"
port = 0
port_file = "{os.path.join(work, 'port')}"
"""
    path = os.path.join(work, name)
    with open(path, "w") as f:
        f.write(text)
    return path


class Palvold:
    """One run of the daemon; its output is collected in memory by a reader thread."""

    def __init__(self, build, config, work, env=None):
        self.port_file = os.path.join(work, "port")
        if os.path.exists(self.port_file):
            os.unlink(self.port_file)
        self.lines = []
        self.proc = subprocess.Popen([os.path.join(build, "daemon", "palvold"), "--config", config], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, env=dict(os.environ, **(env or {})))
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        self.port = None

    def _read(self):
        for line in iter(self.proc.stdout.readline, b""):
            self.lines.append(line.decode(errors="replace"))

    def text(self):
        return "".join(self.lines)

    def wait_log(self, pattern, timeout):
        return wait_log(self.proc, self.text, pattern, timeout)

    def wait_running(self, timeout=20):
        self.wait_log(r"running: arch", timeout)
        with open(self.port_file) as f:
            self.port = int(f.read())
        return self.port

    def kill(self, sig):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        rc = self.proc.wait(timeout=10)
        self.reader.join(timeout=5)
        return rc


class Plc:
    """The PLC's side of the handshake (docs/modbus.md, "The handshake")."""

    def __init__(self, port):
        self.c = ModbusTcpClient("127.0.0.1", port=port, timeout=2, retries=0)
        if not self.c.connect():
            raise AssertionError("cannot connect to palvold on port %d" % port)

    def read(self):
        """The input registers (N_INPUT of them), or None when the request failed (the daemon is gone)."""
        try:
            r = self.c.read_input_registers(0, N_INPUT, slave=1)
        except Exception:  # pymodbus raises ConnectionException and others once the peer is gone
            return None
        return None if r.isError() else r.registers

    def trigger(self):
        try:
            return not self.c.write_register(0, 1, slave=1).isError()
        except Exception:
            return False

    def ack(self, seq):
        """True when palvold answered the acknowledgement: it is checked and will be taken at the
        cycle's next turn; registers 21-22 show when it has been (docs/modbus.md)."""
        try:
            return not self.c.write_registers(1, [seq >> 16, seq & 0xFFFF], slave=1).isError()
        except Exception:
            return False

    def wait(self, cond, timeout, what):
        end = time.monotonic() + timeout
        regs = None
        while time.monotonic() < end:
            regs = self.read()
            if regs is not None and cond(regs):
                return regs
            time.sleep(0.02)
        raise AssertionError("timeout waiting for %s: %s" % (what, regs))

    def close(self):
        self.c.close()


def journal_files(journal, keep):
    """The journal and its rotated files, oldest first."""
    return [p for p in ["%s.%d" % (journal, k) for k in range(keep, 0, -1)] + [journal] if os.path.exists(p)]


_cache = {}  # (path, inode, size, mtime) -> parsed: a rotated file is read once


def journal_results(palvol, path):
    """`palvol journal export --csv` of one file: a list of (sequence, values, acknowledged); raises on a
    damaged file (exit 3) or an error, since SIGKILL alone never tears a record."""
    st = os.stat(path)
    key = (path, st.st_ino, st.st_size, st.st_mtime_ns)
    if key in _cache:
        return _cache[key]
    out = subprocess.run([palvol, "journal", "export", "--csv", path], capture_output=True, text=True, timeout=30)
    if out.returncode != 0:
        raise AssertionError("palvol journal export --csv %s: exit %d: %s" % (path, out.returncode, out.stderr))
    show = subprocess.run([palvol, "journal", "show", path], capture_output=True, text=True, timeout=30)
    if show.returncode != 0:
        raise AssertionError("palvol journal show %s: exit %d: %s" % (path, show.returncode, show.stderr))
    rows = []
    for r in csv.DictReader(io.StringIO(out.stdout)):
        t = r["time_utc"]  # 2026-12-18T12:00:00.123Z
        secs = calendar.timegm(time.strptime(t[:19], "%Y-%m-%dT%H:%M:%S"))
        method = {v: k for k, v in METHODS.items()}.get(r["method"], -1)
        values = (int(r["volume_cm3"]), int(r["length_mm"]), int(r["width_mm"]), int(r["height_mm"]), int(r["valid"]), method,
                  round(float(r["compute_ms"]) * 10), secs, int(r["calibration_id"], 16))
        rows.append((int(r["sequence"]), values, r["acknowledged"] == "1"))
    last_acked = int(re.search(r"last acknowledged (\d+)", show.stdout).group(1))
    _cache[key] = rows, last_acked
    return rows, last_acked
