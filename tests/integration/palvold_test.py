#!/usr/bin/python3
"""palvold as the PLC sees it: the real daemon on 127.0.0.1 with the simulated arch, driven by
clients that no one here wrote (Debian's pymodbus, mbpoll, socat) and by raw sockets.

usage: palvold_test.py SCENARIO BUILD_DIR SOURCE_DIR
scenarios: tcp, restart, config, sighup, rtu, replay, access, siege
Every wait is bounded; a scenario fails on the first wrong answer.
"""
import csv
import json
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

from pymodbus.client import ModbusTcpClient

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from palvold_harness import (AVAILABLE, CALIB, CALIB_OK, COMPUTE, FAULT, FAULT_BIT, HEARTBEAT, HEIGHT, LAST_ACKED,  # noqa: E402
                             LENGTH, MEASURING, METHOD, N_INPUT, OVERRUN, OVERRUNS, PALLET, QUEUED, READY, REASON,
                             RESULT_VALID, SEQ, STATE, STATUS, TIME, VALIDITY, VOLUME, WIDTH, u32, wait_log)

SCENARIO, BUILD, SRC = sys.argv[1], os.path.abspath(sys.argv[2]), os.path.abspath(sys.argv[3])
PALVOLD = os.path.join(BUILD, "daemon", "palvold")
PALVOL = os.path.join(BUILD, "daemon", "palvol")
SCENE = "case09.json"
WORK = tempfile.mkdtemp(prefix="palvold-test-")



def png_header(path):
    """(bit depth, colour type, tEXt chunks) of a PNG file, walked chunk by chunk."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    at, text, ihdr = 8, {}, None
    while at + 12 <= len(data):
        n = struct.unpack(">I", data[at:at + 4])[0]
        kind, body = data[at + 4:at + 8], data[at + 8:at + 8 + n]
        if kind == b"IHDR":
            ihdr = (body[8], body[9])
        elif kind == b"tEXt":
            key, _, value = body.partition(b"\0")
            text[key.decode("latin-1")] = value.decode("latin-1")
        at += 12 + n
    return ihdr[0], ihdr[1], text


def check(cond, what):
    if not cond:
        raise AssertionError(what)
    print("  ok:", what)


def scene_truth():
    s = json.load(open(os.path.join(SRC, "etc", "scenes", SCENE)))
    vol = sum(b["size"][0] * b["size"][1] * b["size"][2] for b in s["boxes"])
    height = max(b["at"][2] + b["size"][2] for b in s["boxes"])
    return vol * 1e6, height * 1000.0  # cm3, mm


def write_config(name, **over):
    cal = os.path.join(WORK, "calibration.toml")
    if not os.path.exists(cal):
        shutil.copy(os.path.join(SRC, "etc", "arch", "paper.toml"), cal)
    v = dict(scenes=SCENE, interval="0", depth="2", journal=os.path.join(WORK, "journal.bin"), max_bytes="1048576",
             tcp="[modbus.tcp]\nbind = \"127.0.0.1\"\nport = 0\nmax_clients = 4\nport_file = \"%s\"\n" % os.path.join(WORK, "port"),
             rtu="", extra="", evidence="")
    v.update(over)
    text = f"""[camera]
backend = "sim"
arch_file = "{SRC}/etc/arch/paper.toml"
scenes_dir = "{SRC}/etc/scenes"
scenes = "{v['scenes']}"
pass_interval_s = {v['interval']}
seed = 3

[calibration]
file = "{cal}"

[cycle]
queue_depth = {v['depth']}
fault_retry_s = 0.2
{v['extra']}
[journal]
path = "{v['journal']}"
max_bytes = {v['max_bytes']}

[modbus]
byte_timeout_s = 0.2

{v['evidence']}
{v['tcp']}
{v['rtu']}
"""
    path = os.path.join(WORK, name)
    open(path, "w").write(text)
    return path


class Daemon:
    def __init__(self, config, env=None, wait_for="running", preexec=None):
        port_file = os.path.join(WORK, "port")
        if os.path.exists(port_file):
            os.unlink(port_file)
        self.log_path = os.path.join(WORK, "palvold.log")
        self.log = open(self.log_path, "a")
        self.start_at = self.log.tell()
        # Through a pipe, so that a file-size limit on the daemon does not apply to its log.
        self.proc = subprocess.Popen([PALVOLD, "--config", config], stderr=subprocess.STDOUT, stdout=subprocess.PIPE,
                                     env=dict(os.environ, **(env or {})), preexec_fn=preexec)
        self.copier = threading.Thread(target=self._copy, daemon=True)
        self.copier.start()
        self.wait_log(wait_for, 20)
        self.port = int(open(port_file).read()) if os.path.exists(port_file) else None

    def _copy(self):
        for line in iter(self.proc.stdout.readline, b""):
            self.log.write(line.decode(errors="replace"))
            self.log.flush()

    def text(self):
        with open(self.log_path) as f:
            f.seek(self.start_at)
            return f.read()

    def wait_log(self, pattern, timeout):
        return wait_log(self.proc, self.text, pattern, timeout)

    def stop(self, sig=signal.SIGTERM):
        self.proc.send_signal(sig)
        rc = self.proc.wait(timeout=5)
        self.copier.join(timeout=5)
        self.log.close()
        return rc


def client(port):
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    assert c.connect(), "connect"
    return c


def read(c):
    r = c.read_input_registers(0, N_INPUT, slave=1)
    assert not r.isError(), r
    return r.registers


def wait_regs(c, cond, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        regs = read(c)
        if cond(regs):
            return regs
        time.sleep(0.02)
    raise AssertionError("timeout waiting for " + what + ": " + str(read(c)))


def exception_code(r):
    return getattr(r, "exception_code", None)


def mbpoll(*args, target=None):
    cmd = ["mbpoll", "-a", "1", "-0", "-1", "-o", "2"] + list(args)
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=10)
    return out.returncode, out.stdout + out.stderr


def mbpoll_registers(text):
    return {int(a): int(b) for a, b in re.findall(r"^\[(\d+)\]:\s+(-?\d+)", text, re.M)}


def trigger(c):
    r = c.write_register(0, 1, slave=1)
    assert not r.isError(), r


def ack(c, seq):
    """The PLC's acknowledgement: a write is answered at once and takes effect at the cycle's next
    turn, so a PLC waits for the last-acknowledged registers to show its number (docs/modbus.md)."""
    r = c.write_registers(1, [seq >> 16, seq & 0xFFFF], slave=1)
    if not r.isError():
        wait_regs(c, lambda regs: u32(regs, LAST_ACKED) >= seq, 2, "ack %d applied" % seq)
    return r


# ---------------------------------------------------------------------------------------------
def scenario_tcp():
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify_path = os.path.join(WORK, "notify.sock")
    notify.bind(notify_path)
    notify.settimeout(3)
    evidence = os.path.join(WORK, "evidence")
    d = Daemon(write_config("tcp.toml", evidence='[evidence]\ndir = "%s"\nkeep = 2\n' % evidence), env={"NOTIFY_SOCKET": notify_path, "WATCHDOG_USEC": "400000"})
    try:
        msgs = set()
        end = time.monotonic() + 3
        while ("READY=1" not in msgs or "WATCHDOG=1" not in msgs) and time.monotonic() < end:
            msgs.update(notify.recv(4096).decode().split("\n"))
        check("READY=1" in msgs and "WATCHDOG=1" in msgs, "sd_notify: READY=1 and WATCHDOG=1 on $NOTIFY_SOCKET")

        c = client(d.port)
        regs = read(c)
        check(regs[STATUS] & READY and regs[STATUS] & CALIB_OK and not regs[STATUS] & AVAILABLE,
              "status: ready, calibration ok, nothing published (status %#x)" % regs[STATUS])
        hb = regs[HEARTBEAT]
        wait_regs(c, lambda r: r[HEARTBEAT] != hb, 2.5, "heartbeat")
        check(True, "heartbeat moves within a second")

        # Trigger with pymodbus, read the result with pymodbus and with mbpoll.
        t0 = time.monotonic()
        trigger(c)
        regs = wait_regs(c, lambda r: r[STATUS] & AVAILABLE, 10, "first result")
        cycle_s = time.monotonic() - t0
        truth_cm3, truth_h = scene_truth()
        seq, vol = u32(regs, SEQ), u32(regs, VOLUME)
        check(seq == 1, "first sequence number is 1")
        check(regs[VALIDITY] == 1 and regs[STATUS] & RESULT_VALID and regs[METHOD] == 2,
              "result valid, method heightmap")
        err = abs(vol - truth_cm3) / truth_cm3
        check(err < 0.08, "volume %d cm3 vs the scene's truth %.0f cm3 (%.1f %%)" % (vol, truth_cm3, err * 100))
        check(abs(regs[HEIGHT] - truth_h) < 10, "height %d mm vs truth %.0f mm" % (regs[HEIGHT], truth_h))
        log = d.wait_log(r"result seq=1 scene=\S+ volume_cm3=(\d+)", 2)
        check(int(log.group(1)) == vol, "the log's volume equals the registers'")
        print("  trigger -> result published: %.3f s; compute %.1f ms" % (cycle_s, regs[COMPUTE] / 10))
        rc, out = mbpoll("-m", "tcp", "-p", str(d.port), "-t", "3", "-r", "0", "-c", str(N_INPUT), "127.0.0.1")
        m = mbpoll_registers(out)
        check(rc == 0 and [m.get(i) for i in range(N_INPUT)][4:15] == regs[4:15], "mbpoll reads the same result")
        rc, out = mbpoll("-m", "tcp", "-p", str(d.port), "-t", "3:int", "-B", "-r", str(VOLUME), "-c", "1", "127.0.0.1")
        check(rc == 0 and mbpoll_registers(out).get(VOLUME) == vol, "mbpoll 32-bit, high word first: volume %d" % vol)

        # Two clients at once (and mbpoll as a third while both stay connected).
        c2 = client(d.port)
        for _ in range(5):
            a, b = read(c), read(c2)
            assert u32(a, SEQ) == u32(b, SEQ) == 1
        rc, out = mbpoll("-m", "tcp", "-p", str(d.port), "-t", "3", "-r", "4", "-c", "2", "127.0.0.1")
        check(rc == 0 and mbpoll_registers(out).get(5) == 1, "two pymodbus clients and mbpoll served together")

        # Ack handshake and the queue: a second result waits behind the first.
        trigger(c2)
        wait_regs(c, lambda r: r[QUEUED] == 2, 10, "second result queued")
        regs = read(c)
        check(u32(regs, SEQ) == 1, "result 1 stays published until acknowledged (queue 2)")
        trigger(c)  # queue_depth = 2: this pallet is an overrun
        regs = wait_regs(c, lambda r: r[STATUS] & OVERRUN, 3, "overrun")
        check(regs[OVERRUNS] == 1 and regs[QUEUED] == 2, "third pallet with the queue full: overrun flag and count")
        check(exception_code(ack(c, 2)) == 3, "ack of a sequence that is not the published one: exception 3")
        check(not ack(c, 1).isError(), "ack 1 taken")
        regs = read(c2)
        check(u32(regs, SEQ) == 2 and u32(regs, LAST_ACKED) == 1 and regs[QUEUED] == 1, "result 2 published after ack 1")
        check(not ack(c2, 1).isError(), "a repeated ack (lost reply) is not an error")
        hold = c.read_holding_registers(0, 3, slave=1)
        check(not hold.isError() and hold.registers == [0, 0, 1], "holding registers read: command 0, ack = last taken")
        check(not c.write_register(0, 2, slave=1).isError(), "clear fault taken")
        wait_regs(c, lambda r: not r[STATUS] & OVERRUN, 2, "clear fault resets overrun")
        check(not ack(c, 2).isError() and not read(c)[STATUS] & AVAILABLE, "ack 2: nothing left to publish")

        # Bad addresses and values.
        check(exception_code(c.read_input_registers(60, 10, slave=1)) == 2, "read past the input registers (65): exception 2")
        check(exception_code(c.read_holding_registers(13, 1, slave=1)) == 2, "read an unknown holding register: exception 2")
        check(exception_code(c.write_register(14, 1, slave=1)) == 2, "write an unknown register: exception 2")
        check(exception_code(c.write_register(7, 0x4142, slave=1)) == 2, "write into the load ID's middle: exception 2")
        check(exception_code(c.write_register(1, 5, slave=1)) == 2, "write half of the 32-bit ack: exception 2")
        check(exception_code(c.write_register(0, 99, slave=1)) == 3, "unknown command value: exception 3")
        check(exception_code(c.write_coil(0, True, slave=1)) == 2, "write a coil (there are none): exception 2")
        check(exception_code(c.read_discrete_inputs(0, 1, slave=1)) == 2, "read a discrete input: exception 2")
        rc, out = mbpoll("-m", "tcp", "-p", str(d.port), "-t", "4", "-r", "5", "127.0.0.1", "1")
        check(rc != 0 and "llegal data address" in out, "mbpoll write to an unknown address: illegal data address")
        rc, out = mbpoll("-m", "tcp", "-p", str(d.port), "-t", "4", "-r", "0", "127.0.0.1", "7")
        check(rc != 0 and "llegal data value" in out, "mbpoll command 7: illegal data value")

        # A client that disconnects mid-request; one that stalls mid-request; garbage bytes.
        s = socket.create_connection(("127.0.0.1", d.port), timeout=2)
        s.sendall(bytes([0, 1, 0, 0, 0, 6, 1, 4, 0]))  # 9 of 12 bytes
        s.close()
        stall = socket.create_connection(("127.0.0.1", d.port), timeout=2)
        stall.sendall(bytes([0, 2, 0, 0, 0, 6, 1, 4]))
        t = time.monotonic()
        read(c)
        check(time.monotonic() - t < 0.4, "a stalled half request does not delay the others (its deadline is 0.5 s)")
        # Not Modbus TCP: an HTTP line, a wrong protocol id, a length field that does not match;
        # each such client is dropped (its socket closed), the others served.
        for what, frame in (("an HTTP request", b"GET / HTTP/1.1\r\nHost: x\r\n\r\n"),
                            ("protocol id 1", bytes([0, 9, 0, 1, 0, 6, 1, 4, 0, 0, 0, 1])),
                            ("a length field of 9 for 6 bytes", bytes([0, 9, 0, 0, 0, 9, 1, 4, 0, 0, 0, 1]))):
            h = socket.create_connection(("127.0.0.1", d.port), timeout=2)
            h.sendall(frame)
            h.settimeout(2)
            try:
                dropped = h.recv(64) == b""  # closed
            except ConnectionResetError:
                dropped = True  # closed with the rest of its bytes unread
            except socket.timeout:
                dropped = False
            h.close()
            check(dropped, "%s: no answer, the client dropped" % what)
        # Read device identification (0x2B/0x0E, as SCADA tools probe) is answered; a function
        # the map does not know (0x08, diagnostics) gets exception 1; the client stays.
        p = socket.create_connection(("127.0.0.1", d.port), timeout=2)
        p.sendall(bytes([0, 5, 0, 0, 0, 5, 1, 0x2B, 0x0E, 0x01, 0x00]))
        answer = p.recv(256)
        p.sendall(bytes([0, 6, 0, 0, 0, 6, 1, 0x08, 0, 0, 0x12, 0x34]))
        diag = p.recv(64)
        p.sendall(bytes([0, 7, 0, 0, 0, 6, 1, 4, 0, 0, 0, 1]))
        again = p.recv(64)
        p.close()
        check(answer[:2] == bytes([0, 5]) and answer[7:11] == bytes([0x2B, 0x0E, 1, 0x83]) and
              diag == bytes([0, 6, 0, 0, 0, 3, 1, 0x88, 1]) and len(again) == 11,
              "function 0x2B answered, 0x08 exception 1 (illegal function), and the client is served on")
        # Another unit id gets no answer; 255 and the configured 1 do.
        for unit, answered in ((99, False), (0, False), (255, True), (1, True)):
            u = socket.create_connection(("127.0.0.1", d.port), timeout=2)
            u.sendall(bytes([0, 7, 0, 0, 0, 6, unit, 4, 0, 0, 0, 1]))
            u.settimeout(0.5)
            try:
                answer = u.recv(64)
            except socket.timeout:
                answer = None
            u.close()
            check((answer is not None and len(answer) == 11) == answered,
                  "unit id %d: %s" % (unit, "answered" if answered else "no answer"))
        g = socket.create_connection(("127.0.0.1", d.port), timeout=2)
        g.sendall(os.urandom(700) + b"\xff" * 300)
        time.sleep(0.3)
        g.close()
        stall.close()
        trigger(c)
        regs = wait_regs(c, lambda r: r[STATUS] & AVAILABLE, 10, "result after abuse")
        check(u32(regs, SEQ) == 3 and d.proc.poll() is None, "after disconnects and garbage the service measures on")

        # max_clients = 4: c and c2 are connected and active; two more fit, the fifth is closed at once.
        read(c2)
        extra = [socket.create_connection(("127.0.0.1", d.port), timeout=2) for _ in range(3)]
        read(c)  # the loop has accepted them by the time it answers this
        closed = []
        for s in extra:
            s.settimeout(0.3)
            try:
                closed.append(s.recv(1) == b"")
            except socket.timeout:
                closed.append(False)
        check(closed == [False, False, True] and not read(c2)[STATUS] & FAULT_BIT,
              "a client beyond max_clients, all of them active, is closed at once; the others are served")
        # Once the silent ones have been silent for a second, a newcomer takes the place of the
        # longest silent: a port full of dead connections does not lock the PLC out.
        time.sleep(1.2)
        read(c)
        read(c2)
        newcomer = ModbusTcpClient("127.0.0.1", port=d.port)
        newcomer.connect()
        check(not newcomer.read_input_registers(0, N_INPUT, slave=1).isError(), "a newcomer is served when the table is full of silent clients")
        extra[0].settimeout(1)
        try:
            evicted = extra[0].recv(1) == b""
        except (socket.timeout, ConnectionResetError):
            evicted = False
        check(evicted and not read(c)[STATUS] & FAULT_BIT and not read(c2)[STATUS] & FAULT_BIT,
              "the longest silent client made room; the active ones are still served")
        newcomer.close()
        for s in extra:
            s.close()

        # A fault with a code, and recovery by itself when the cause goes.
        cal = os.path.join(WORK, "calibration.toml")
        os.rename(cal, cal + ".away")
        trigger(c)
        regs = wait_regs(c, lambda r: r[STATUS] & FAULT_BIT, 3, "calibration fault")
        check(regs[FAULT] == 3 and not regs[STATUS] & CALIB_OK and u32(regs, SEQ) == 3,
              "calibration missing: fault 3, result 3 still published")
        os.rename(cal + ".away", cal)
        regs = wait_regs(c, lambda r: not r[STATUS] & FAULT_BIT, 3, "recovery")
        check(regs[FAULT] == 0 and regs[STATUS] & CALIB_OK, "calibration back: the fault clears by itself")
        c.close()
        c2.close()
    finally:
        rc = d.stop()
    check(rc == 0 and "stopped:" in d.text(), "SIGTERM: clean stop, exit 0")
    kept = sorted(os.listdir(evidence))
    check(kept == ["seq-00000002", "seq-00000003"] and os.path.exists(os.path.join(evidence, kept[-1], "capture.json")),
          "evidence of the last 2 results kept: %s" % kept)
    # Beside each raw 16-bit depth PNG a viewable 8-bit RGB one, and the top view, stamped with the
    # result's sequence and calibration id (tEXt chunks, read from the file's bytes).
    last = os.path.join(evidence, kept[-1])
    for cam in json.load(open(os.path.join(last, "capture.json")))["cameras"]:
        raw = png_header(os.path.join(last, cam["name"] + ".depth.png"))
        view = png_header(os.path.join(last, cam["name"] + ".depth-view.png"))
        check(raw[:2] == (16, 0) and view[:2] == (8, 2), "evidence %s: raw depth 16-bit grey, depth view 8-bit RGB" % cam["name"])
        check(view[2].get("palvol:sequence") == "3" and view[2].get("palvol:picture") == "depth",
              "evidence %s: depth view stamped with sequence 3" % cam["name"])
    top = png_header(os.path.join(last, "top-view.png"))
    result = json.load(open(os.path.join(last, "result.json")))
    check(top[:2] == (8, 2) and top[2].get("palvol:calibration_id") == "%08x" % result["calibration_id"]
          and top[2].get("palvol:time_utc") == result["time_utc"] and "palvol:scale_m_per_px" in top[2],
          "evidence top view: 8-bit RGB, stamped with the result's calibration id and time, its scale")
    # The evidence is the frames: measured again on a workstation it gives the published result.
    published = json.load(open(os.path.join(evidence, kept[-1], "result.json")))
    out = subprocess.run([PALVOL, "measure", "--json", "--method", "heightmap", os.path.join(evidence, kept[-1])],
                         capture_output=True, text=True, timeout=60)
    again = json.loads(out.stdout)
    vol = round(again["methods"]["heightmap"]["volume_m3"] * 1e6)
    check(out.returncode == 0 and published["sequence"] == 3 and vol == published["volume_cm3"],
          "evidence re-measured: %d cm3, published %d cm3" % (vol, published["volume_cm3"]))
    report = os.path.join(WORK, "report")
    out = subprocess.run([PALVOL, "measure", "--report", report, os.path.join(evidence, kept[-1])], capture_output=True,
                         text=True, timeout=60)
    check(out.returncode == 0 and "with palvold's sequence" in out.stdout
          and png_header(os.path.join(report, "top-view.png"))[2].get("palvol:sequence") == "3",
          "its pictures drawn from the evidence with palvol measure --report, stamped from its result.json")
    print("  " + d.wait_log(r"stopped: .*", 1).group(0))


def scenario_restart():
    cfg = write_config("restart.toml", depth="4")
    d = Daemon(cfg)
    c = client(d.port)
    for n in (1, 2):
        trigger(c)
        wait_regs(c, lambda r: r[QUEUED] == n, 10, "result %d" % n)
    check(not ack(c, 1).isError(), "ack 1 before the restart")
    before = read(c)
    check(u32(before, SEQ) == 2, "result 2 published, not acknowledged")
    c.close()
    check(d.stop() == 0, "stopped with result 2 unacknowledged")

    d = Daemon(cfg)
    c = client(d.port)
    after = read(c)
    check(u32(after, SEQ) == 2 and after[4:15] == before[4:15] and after[QUEUED] == 1,
          "after the restart result 2 is published again, same values")
    check("1 to publish again" in d.text(), "the log says one result is published again")
    check(not ack(c, 2).isError(), "ack 2")
    trigger(c)
    regs = wait_regs(c, lambda r: r[STATUS] & AVAILABLE, 10, "result 3")
    check(u32(regs, SEQ) == 3, "numbering continues: 3")
    c.close()
    d.stop()

    journal = os.path.join(WORK, "journal.bin")
    out = subprocess.run([PALVOL, "journal", "show", journal], capture_output=True, text=True, timeout=10)
    check(out.returncode == 0 and out.stdout.count("result ") == 3 and "(unacknowledged)" in out.stdout,
          "palvol journal show: 3 results, the last unacknowledged")
    out = subprocess.run([PALVOL, "journal", "export", "--csv", journal], capture_output=True, text=True, timeout=10)
    rows = list(csv.reader(out.stdout.strip().split("\n")))
    acked = rows[0].index("acknowledged") if rows and "acknowledged" in rows[0] else -1
    check(out.returncode == 0 and rows[0][0] == "sequence" and len(rows) == 4 and rows[1][0] == "1" and acked > 0
          and rows[3][acked] == "0" and rows[0][12:15] == ["drift_camera", "drift_mm", "load_id"],
          "palvol journal export --csv: header and 3 rows, the last unacknowledged, the drift and map-2 columns")

    # A power cut mid-write: the last record is torn.
    size = os.path.getsize(journal)
    with open(journal, "r+b") as f:
        f.truncate(size - 20)
    out = subprocess.run([PALVOL, "journal", "show", journal], capture_output=True, text=True, timeout=10)
    check(out.returncode == 3 and "torn record (108 of 128 bytes: a result and its extension)" in out.stderr,
          "journal show reports the torn record (the last result and its extension, one write)")
    d = Daemon(cfg)
    check(re.search(r"journal: .*: offset \d+: torn record", d.text()) is not None, "palvold reports the torn record")
    c = client(d.port)
    regs = read(c)
    check(not regs[STATUS] & AVAILABLE and u32(regs, LAST_ACKED) == 2, "the torn result is skipped, not trusted")
    trigger(c)
    regs = wait_regs(c, lambda r: r[STATUS] & AVAILABLE, 10, "result after torn")
    check(u32(regs, SEQ) == 3, "the next result takes the torn one's never-published number 3")
    c.close()
    d.stop()
    check(os.path.getsize(journal) % 64 == 0, "the journal is whole records again")

    # A whole record corrupted after it was published (its number 3 is on the PLC's side): the
    # restart must not issue 3 again; numbering goes on above the sequence mark. The last result
    # is followed by its extension: the result's own record is hit.
    with open(journal, "r+b") as f:
        f.seek(os.path.getsize(journal) - 128 + 30)
        f.write(b"\x07")
    d = Daemon(cfg)
    d.wait_log(r"numbering goes on above the sequence mark 1000", 5)
    c = client(d.port)
    trigger(c)
    regs = wait_regs(c, lambda r: r[STATUS] & AVAILABLE and u32(r, SEQ) != 3, 10, "result after a corrupt record")
    check(u32(regs, SEQ) == 1001, "after a corrupt published record numbering goes on above the mark: %d" % u32(regs, SEQ))
    c.close()
    d.stop()
    check(os.path.exists(journal + ".1"), "the damaged journal is kept as .1, the journal started over whole")
    d = Daemon(cfg)  # the next start reads a whole journal: no second jump
    c = client(d.port)
    regs = read(c)
    check(u32(regs, SEQ) == 1001 and not ack(c, 1001).isError(), "1001, unacknowledged, is published again and taken")
    trigger(c)
    regs = wait_regs(c, lambda r: r[STATUS] & AVAILABLE and u32(r, SEQ) > 1001, 10, "result after the restart")
    check(u32(regs, SEQ) == 1002 and "damaged or missing" not in d.text(), "the start after that goes on at 1002, no second jump")
    c.close()
    d.stop()

    # Rotation by size: 1 KiB journals hold 16 records (a result and its ack per pass).
    cfg = write_config("rotate.toml", journal=os.path.join(WORK, "rot.bin"), max_bytes="1024", depth="4",
                       extra="compute_budget_s = 10\n", scenes="case10.json")
    d = Daemon(cfg)
    c = client(d.port)
    for n in range(1, 10):
        trigger(c)
        wait_regs(c, lambda r: u32(r, SEQ) == n, 10, "result %d" % n)
        ack(c, n)
    trigger(c)
    wait_regs(c, lambda r: u32(r, SEQ) == 10, 10, "result 10")
    c.close()
    d.stop()
    check(os.path.exists(os.path.join(WORK, "rot.bin.1")) and os.path.getsize(os.path.join(WORK, "rot.bin")) <= 1024,
          "rotated by size (rot.bin.1 exists, rot.bin <= 1024 bytes)")
    d = Daemon(cfg)
    c = client(d.port)
    check(u32(read(c), SEQ) == 10, "after rotation and restart the unacknowledged result 10 is back")
    c.close()
    d.stop()

    # The journal cannot be written (a file-size limit of 2.5 records: one result and its
    # extension fit): fault 4, nothing published that is not on disk, and the daemon carries on.
    import resource
    cfg = write_config("full.toml", journal=os.path.join(WORK, "full.bin"))
    d = Daemon(cfg, preexec=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (160, 160)))
    c = client(d.port)
    trigger(c)
    wait_regs(c, lambda r: u32(r, SEQ) == 1, 10, "result 1")
    check(not ack(c, 1).isError(), "ack 1 (its record does not fit: the result would come back after a restart)")
    trigger(c)
    regs = wait_regs(c, lambda r: r[STATUS] & FAULT_BIT, 10, "journal fault")
    check(regs[FAULT] == 4 and not regs[STATUS] & AVAILABLE and u32(regs, LAST_ACKED) == 1,
          "journal write fails: fault 4, the unjournaled result is not published")
    regs = wait_regs(c, lambda r: not r[STATUS] & FAULT_BIT, 3, "journal fault retry")
    check(regs[STATUS] & READY and d.proc.poll() is None, "the fault clears by itself; the daemon is ready for the next pallet")
    c.close()
    d.stop()
    check(os.path.getsize(os.path.join(WORK, "full.bin")) == 128, "the journal holds whole records only")


def scenario_config():
    good = write_config("good.toml")
    out = subprocess.run([PALVOLD, "--check-config", good], capture_output=True, text=True, timeout=20)
    check(out.returncode == 0 and "configuration OK" in out.stdout, "--check-config accepts a good file")
    lines = open(good).read().split("\n")

    def broken(name, edit, expect, modes=("--check-config",)):
        text = edit(open(good).read())
        path = os.path.join(WORK, name)
        open(path, "w").write(text)
        for mode in modes:
            o = subprocess.run([PALVOLD, mode, path], capture_output=True, text=True, timeout=20)
            ok = o.returncode == 2 and all(re.search(e, o.stderr) for e in expect)
            if not ok:
                raise AssertionError("%s %s: rc %d, stderr: %s (expected %s)" % (mode, name, o.returncode, o.stderr, expect))
        check(True, "%s: %s" % (name, o.stderr.strip()))

    esc = re.escape(WORK)
    both = ("--check-config", "--config")
    broken("syntax.toml", lambda t: t.replace("seed = 3", "seed = = 3"), [esc + r"/syntax.toml:\d+:\d+"], both)
    broken("typo.toml", lambda t: t.replace("queue_depth", "queue_dept"),
           [r"syntax|typo.toml:\d+: cycle.queue_dept: unknown field"])
    broken("type.toml", lambda t: t.replace("queue_depth = 2", "queue_depth = \"two\""),
           [r"type.toml:\d+: cycle.queue_depth: expected an integer in \[1, 64\], got \"two\""], both)
    broken("range.toml", lambda t: t.replace("queue_depth = 2", "queue_depth = 1000"),
           [r"range.toml:\d+: cycle.queue_depth: expected an integer in \[1, 64\], got 1000"])
    broken("missing.toml", lambda t: t.replace('scenes_dir = "', 'scenes_folder = "'),
           [r"missing.toml:\d+: camera.scenes_folder: unknown field"])
    broken("missing2.toml", lambda t: re.sub(r'path = ".*journal.bin"\n', "", t),
           [r"missing2.toml:\d+: journal: missing field 'path'"])
    broken("notable.toml", lambda t: t.replace("[calibration]", "[calibrations]"), [r"unknown field"])
    # A file at journal.path that is not a journal: refused, and left exactly as it was.
    stranger = os.path.join(WORK, "not-a-journal.txt")
    open(stranger, "w").write("someone else's data\n")
    broken("stranger.toml", lambda t: re.sub(r'path = ".*journal.bin"', 'path = "%s"' % stranger, t),
           [re.escape(stranger) + r": is not a palvol journal .* it is left untouched"])
    o = subprocess.run([PALVOLD, "--config", os.path.join(WORK, "stranger.toml")], capture_output=True, text=True, timeout=20)
    check(o.returncode == 1 and "is not a palvol journal" in o.stderr and open(stranger).read() == "someone else's data\n",
          "palvold does not start on it, and the file at journal.path is left untouched")
    broken("longpath.toml", lambda t: t.replace(SRC + "/etc/scenes", "/" + "a" * 5000),
           [r"longpath.toml:\d+: camera.scenes_dir: expected a path of at most 4095 bytes"], both)
    broken("dir.toml", lambda t: t.replace(SRC + "/etc/scenes", "/nonexistent/scenes"),
           [r"dir.toml:\d+: camera.scenes_dir: expected an existing directory"], both)
    broken("scene.toml", lambda t: t.replace('scenes = "case09.json"', 'scenes = "case99.json"'),
           [r"scene.toml:\d+: camera.scenes: .*\"case99.json\" is not one"])
    broken("bind.toml", lambda t: t.replace('bind = "127.0.0.1"', 'bind = "localhost"'),
           [r"bind.toml:\d+: modbus.tcp.bind: expected an IPv4 address"])
    broken("baud.toml", lambda t: t + '[modbus.rtu]\ndevice = "/dev/null"\nbaud = 12345\n',
           [r"baud.toml:\d+: modbus.rtu.baud: expected a standard rate"])
    broken("parity.toml", lambda t: t + '[modbus.rtu]\ndevice = "/dev/null"\nparity = "mark"\n',
           [r"parity.toml:\d+: modbus.rtu.parity: expected one of"])
    broken("backend.toml", lambda t: t.replace('backend = "sim"', 'backend = "realsense"'),
           [r"backend.toml:\d+: camera.backend: expected one of"])
    broken("method.toml", lambda t: t.replace("fault_retry_s = 0.2", 'fault_retry_s = 0.2\nmethods = "voxel"'),
           [r"method.toml:\d+: cycle.reported_method: expected a method that `methods` computes"])
    o = subprocess.run([PALVOLD, "--check-config", os.path.join(WORK, "nope.toml")], capture_output=True, text=True, timeout=20)
    check(o.returncode == 2 and "nope.toml" in o.stderr, "a missing file: " + o.stderr.strip())


def scenario_sighup():
    cfg = write_config("hup.toml")
    good = open(cfg).read()
    d = Daemon(cfg)
    c = client(d.port)
    open(cfg, "w").write(good.replace("queue_depth = 2", "queue_depth = many"))
    d.proc.send_signal(signal.SIGHUP)
    m = d.wait_log(r"SIGHUP: (.*); keeping the running configuration", 10)
    check("hup.toml" in m.group(1), "SIGHUP with a bad file: " + m.group(1))
    check(d.proc.poll() is None and read(c)[STATUS] & READY, "still running on the old configuration")
    trigger(c)
    wait_regs(c, lambda r: r[STATUS] & AVAILABLE, 10, "result on the old config")
    open(cfg, "w").write(good.replace("queue_depth = 2", "queue_depth = 1"))
    d.proc.send_signal(signal.SIGHUP)
    d.wait_log(r"SIGHUP: .* re-read", 10)
    trigger(c)
    regs = wait_regs(c, lambda r: r[STATUS] & OVERRUN, 3, "overrun with depth 1")
    check(regs[QUEUED] == 1, "SIGHUP with a good file: the new queue depth (1) applies")
    c.close()
    check(d.stop(signal.SIGINT) == 0 and "SIGINT: stopping" in d.text(), "SIGINT after SIGHUPs: clean stop")


def scenario_access():
    # Writes only from modbus.tcp.write_allow (127.0.0.1 is not in it): reads stay open; a client
    # silent for idle_timeout_s is disconnected.
    tcp = ("[modbus.tcp]\nbind = \"0.0.0.0\"\nport = 0\nmax_clients = 4\nidle_timeout_s = 1\n"
           "write_allow = [\"127.0.0.2\", \"192.168.0.0/16\"]\nport_file = \"%s\"\n") % os.path.join(WORK, "port")
    d = Daemon(write_config("access.toml", tcp=tcp))
    try:
        c = client(d.port)
        regs = read(c)
        check(regs[STATUS] & READY, "reads are open to anyone")
        check(exception_code(c.write_register(0, 1, slave=1)) == 1, "a trigger from outside write_allow: exception 1")
        check(exception_code(c.write_registers(1, [0, 1], slave=1)) == 1, "an acknowledgement from outside write_allow: exception 1")
        d.wait_log(re.escape("a write refused (exception 1): not in modbus.tcp.write_allow"), 5)
        check(d.text().count("a write refused") == 1, "the refusal is logged once per connection")
        time.sleep(0.5)
        check(not read(c)[STATUS] & AVAILABLE, "nothing was triggered")
        s = socket.create_connection(("127.0.0.1", d.port), timeout=3)
        t = time.monotonic()
        try:
            closed = s.recv(1) == b""
        except socket.timeout:
            closed = False
        check(closed and 0.9 < time.monotonic() - t < 2.9, "a silent client is disconnected after idle_timeout_s (%.1f s)" %
              (time.monotonic() - t))
        s.close()
        # A table full of active readers: a newcomer that may write (127.0.0.2, the "PLC") takes
        # the place of a reader, and its writes are taken.
        readers = [client(d.port) for _ in range(4)]
        for r in readers:
            read(r)
        plc = ModbusTcpClient("127.0.0.1", port=d.port, timeout=2, source_address=("127.0.0.2", 0))
        connected = plc.connect()
        w = plc.write_register(0, 1, slave=1) if connected else None
        check(connected and not w.isError(), "the writer outranks an active reader; its trigger is taken (%s, %s)" % (connected, w))
        d.wait_log(r"dropped after .* for 127\.0\.0\.2", 5)
        regs = wait_regs(plc, lambda r: r[STATUS] & AVAILABLE, 10, "the writer's result")
        check(u32(regs, SEQ) == 1, "the writer's trigger measured a pallet")
        plc.close()
        for r in readers:
            r.close()
    finally:
        d.stop()
    # A list that cannot be read is refused with its field.
    bad = write_config("bad_allow.toml", tcp=tcp.replace("192.168.0.0/16", "192.168.0.1/16"))
    o = subprocess.run([PALVOLD, "--check-config", bad], capture_output=True, text=True, timeout=20)
    check(o.returncode == 2 and re.search(r"bad_allow.toml:\d+: modbus.tcp.write_allow: expected IPv4 addresses or networks", o.stderr),
          "write_allow with host bits in a network: refused, naming the field")


def scenario_siege():
    """The PLC (127.0.0.1, in write_allow) under siege from 127.0.0.2-4 while pallets are measured:
    40 idle connections kept open, 10 senders of a 253-byte write one byte every 0.15 s, one
    sending garbage. Every read of the PLC must succeed, also after it reconnects mid-siege, and
    the cycle measures on. Prints the PLC's read latency (a benchmark's figure, not asserted)."""
    tcp = ("[modbus.tcp]\nbind = \"127.0.0.1\"\nport = 0\nmax_clients = 8\nwrite_allow = [\"127.0.0.1\"]\n"
           "port_file = \"%s\"\n") % os.path.join(WORK, "port")
    d = Daemon(write_config("siege.toml", tcp=tcp, depth="4"))
    stop = threading.Event()
    tally = {"connects": 0}

    def attacker(source, behaviour):
        s = None
        while not stop.is_set():
            try:
                if s is None:
                    s = socket.create_connection(("127.0.0.1", d.port), timeout=1, source_address=(source, 0))
                    tally["connects"] += 1
                behaviour(s)
            except OSError:
                if s:
                    s.close()
                s = None
                stop.wait(0.05)
        if s:
            s.close()

    def idle(s):
        s.settimeout(0.5)
        try:
            if s.recv(1) == b"":
                raise OSError("closed")
        except socket.timeout:
            pass

    def slow(s):
        frame = bytes([0, 1, 0, 0, 0, 253, 1, 0x10, 0, 1, 0, 123, 246]) + bytes(246)
        for b in frame:
            if stop.is_set():
                return
            s.sendall(bytes([b]))
            stop.wait(0.15)

    def garbage(s):
        s.sendall(os.urandom(64))
        stop.wait(0.01)

    threads = [threading.Thread(target=attacker, args=("127.0.0.2", idle), daemon=True) for _ in range(40)]
    threads += [threading.Thread(target=attacker, args=("127.0.0.3", slow), daemon=True) for _ in range(10)]
    threads += [threading.Thread(target=attacker, args=("127.0.0.4", garbage), daemon=True)]
    latencies, failures, acked, triggers_refused = [], 0, set(), 0
    try:
        plc = client(d.port)
        for t in threads:
            t.start()
        time.sleep(1.5)  # the PLC silent meanwhile: readers may not take its place
        start_beat = read(plc)[HEARTBEAT]
        end = time.monotonic() + 8
        next_pass = time.monotonic()
        reconnected = False
        while time.monotonic() < end:
            if not reconnected and time.monotonic() > end - 4:
                plc.close()  # a network blip: the PLC connects again into a full table
                plc = client(d.port)
                reconnected = True
            t0 = time.monotonic()
            r = plc.read_input_registers(0, N_INPUT, slave=1)
            if r.isError():
                failures += 1
                continue
            latencies.append(time.monotonic() - t0)
            regs = r.registers
            if regs[STATUS] & AVAILABLE:
                seq = u32(regs, SEQ)
                if not plc.write_registers(1, [seq >> 16, seq & 0xFFFF], slave=1).isError():
                    acked.add(seq)
            if time.monotonic() >= next_pass and not regs[STATUS] & MEASURING:
                triggers_refused += plc.write_register(0, 1, slave=1).isError()
                next_pass = time.monotonic() + 1.0
            time.sleep(0.02)
        beats = (read(plc)[HEARTBEAT] - start_beat) & 0xFFFF
        plc.close()
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=3)
        rc = d.stop()
    latencies.sort()
    p = lambda q: latencies[min(len(latencies) - 1, int(q * len(latencies)))] * 1e3
    results = len(acked)
    print("  siege: %d attacker connections; the PLC: %d reads, %d failed, latency p50 %.1f ms, p99 %.1f ms, max %.1f ms; "
          "%d results acknowledged, heartbeat +%d in 8 s" % (tally["connects"], len(latencies), failures, p(0.5), p(0.99),
                                                             latencies[-1] * 1e3, results, beats))
    print("  " + d.wait_log(r"stopped: .*", 1).group(0))
    check(failures == 0 and len(latencies) > 150 and triggers_refused == 0,
          "every read and trigger of the PLC answered under siege, also after it reconnected")
    lines = d.text().count("\n")
    check(lines < 250,
          "the log is not flooded: %d lines for %d connections" % (lines, tally["connects"]))
    check(results >= 4 and beats >= 6, "the cycle measures on under siege: %d results, heartbeat +%d" % (results, beats))
    check(tally["connects"] > 51 and rc == 0, "the attackers were dropped and came back; clean stop")


def scenario_rtu():
    socat = subprocess.Popen(["socat", "-d", "-d", "pty,raw,echo=0", "pty,raw,echo=0"], stderr=subprocess.PIPE, text=True)
    try:
        ptys = []
        end = time.monotonic() + 5
        while len(ptys) < 2 and time.monotonic() < end:
            line = socat.stderr.readline()
            ptys += re.findall(r"PTY is (/dev/pts/\d+)", line)
        check(len(ptys) == 2, "socat pty pair %s" % ptys)
        rtu = '[modbus.rtu]\ndevice = "%s"\nbaud = 19200\nparity = "even"\nstop_bits = 1\nunit_id = 7\n' % ptys[0]
        d = Daemon(write_config("rtu.toml", tcp="", rtu=rtu))
        base = ["-m", "rtu", "-b", "19200", "-P", "even", "-s", "1"]
        rc, out = mbpoll(*base, "-a", "7", "-t", "3", "-r", "0", "-c", str(N_INPUT), ptys[1])
        regs = mbpoll_registers(out)
        check(rc == 0 and regs.get(STATUS, 0) & READY, "mbpoll -m rtu reads the status (ready)")
        rc, out = mbpoll(*base, "-a", "7", "-t", "4", "-r", "0", ptys[1], "1")
        check(rc == 0, "mbpoll -m rtu writes the trigger command")
        end = time.monotonic() + 10
        while time.monotonic() < end:
            rc, out = mbpoll(*base, "-a", "7", "-t", "3", "-r", "0", "-c", str(N_INPUT), ptys[1])
            regs = mbpoll_registers(out)
            if regs.get(STATUS, 0) & AVAILABLE:
                break
            time.sleep(0.1)
        truth_cm3, _ = scene_truth()
        vol = (regs[VOLUME] << 16) | regs[VOLUME + 1]
        check(regs.get(SEQ + 1) == 1 and abs(vol - truth_cm3) / truth_cm3 < 0.08,
              "result 1 over RTU: %d cm3 vs truth %.0f" % (vol, truth_cm3))
        rc, out = mbpoll(*base, "-a", "7", "-t", "4", "-r", "9", ptys[1], "1")
        check(rc != 0 and "llegal data address" in out, "RTU write to an unknown address: illegal data address")
        rc, out = mbpoll(*base, "-a", "8", "-t", "3", "-r", "0", "-c", "1", "-o", "0.3", ptys[1])
        check(rc != 0, "another unit id gets no answer")
        check(d.stop() == 0, "SIGTERM: serial line closed, exit 0")
    finally:
        socat.terminate()
        socat.wait(timeout=5)


def scenario_replay():
    """A recorded arch played back through the real-camera path: three cameras streaming into their
    rings, a Modbus trigger takes the frame set nearest to it; memory locked."""
    rec = os.path.join(WORK, "recorded", "seq-00000001")
    out = subprocess.run([PALVOL, "simulate", "--scene", os.path.join(SRC, "etc", "scenes", SCENE), "--seed", "5",
                          "--out", rec], capture_output=True, text=True, timeout=60)
    check(out.returncode == 0, "palvol simulate wrote a capture to replay")
    truth = json.load(open(os.path.join(rec, "capture.json")))["truth"]
    cal = os.path.join(WORK, "calibration.toml")
    shutil.copy(os.path.join(SRC, "etc", "arch", "paper.toml"), cal)
    cfg = os.path.join(WORK, "replay.toml")
    open(cfg, "w").write(f"""[camera]
backend = "replay"
replay_dir = "{os.path.dirname(rec)}"
replay_fps = 30
arch_file = "{SRC}/etc/arch/paper.toml"

[capture]
ring_frames = 4
window_ms = 25
max_wait_ms = 60

[realtime]
lock_memory = true

[calibration]
file = "{cal}"

[cycle]
methods = "heightmap"

[journal]
path = "{os.path.join(WORK, 'journal-replay.bin')}"

[modbus.tcp]
bind = "127.0.0.1"
port = 0
port_file = "{os.path.join(WORK, 'port')}"
""")
    d = Daemon(cfg)
    try:
        m = d.wait_log(r"3 cameras streaming, rings of 4 frames \((\d+) KiB\)", 5)
        check(int(m.group(1)) > 4 * 2200, "rings hold 4 frame sets per camera (%s KiB)" % m.group(1))
        m = d.wait_log(r"memory: (\d+) KiB resident, (\d+) KiB locked", 5)
        rss, locked = int(m.group(1)), int(m.group(2))
        check(locked > 0 and locked >= rss // 2, "memory locked: %d KiB of %d KiB resident" % (locked, rss))
        c = client(d.port)
        wait_regs(c, lambda r: r[STATUS] & READY and not r[STATUS] & FAULT_BIT, 5, "ready with cameras streaming")
        for seq in (1, 2, 3):
            trigger(c)
            regs = wait_regs(c, lambda r: r[STATUS] & AVAILABLE and u32(r, SEQ) == seq, 5, "result %d" % seq)
            vol = u32(regs, VOLUME)
            check(abs(vol - truth["volume_m3"] * 1e6) / (truth["volume_m3"] * 1e6) < 0.05 and abs(regs[HEIGHT] - truth["height_mm"]) < 15,
                  "replayed pass %d: %d cm3, H %d mm vs truth %.0f cm3, %.0f mm" % (seq, vol, regs[HEIGHT], truth["volume_m3"] * 1e6, truth["height_mm"]))
            ack(c, seq)
        # Replay keeps the recording's stamps: each set's skew is the recorded one.
        stamps = [cam["timestamp_ns"] for cam in json.load(open(os.path.join(rec, "capture.json")))["cameras"]]
        recorded = (max(stamps) - min(stamps)) / 1e6
        skews = [float(x) for x in re.findall(r"skew_ms=([0-9.]+)", d.text())]
        # A camera thread that falls a frame behind (a loaded machine) gives its frame of the next
        # or previous 30 fps slot: each frame is then stamped its slot's start plus its recorded
        # offset, so the skew is the distance of two cameras' recorded offsets across whole frame
        # periods, |k * period + o_i - o_j| (k = 0: the recorded skew), and never more than the
        # ±25 ms window allows.
        period = 1000.0 / 30
        offsets = [(t - min(stamps)) / 1e6 for t in stamps]
        whole = all(any(abs(s - abs(k * period + oi - oj)) < 0.05 * period
                        for k in range(-2, 3) for oi in offsets for oj in offsets) for s in skews)
        check(len(skews) == 3 and whole and max(skews) <= 50.0,
              "each result's frames are recorded frames within the window (skew %s ms, recorded %.1f ms)" % (skews, recorded))
        c.close()
        check(d.stop() == 0, "SIGTERM: streams stopped, exit 0")
        m = re.search(r"peak RSS (\d+) KiB", d.text())
        print("  figure: palvold peak RSS with three cameras streaming (replay, memory locked): %s KiB" % m.group(1))
        # palvol record takes frame sets from the same cameras: the recorded frames are the replayed ones.
        outdir = os.path.join(WORK, "recorded-again")
        out = subprocess.run([PALVOL, "record", "--config", cfg, "--out", outdir, "--count", "2", "--interval-ms", "50"],
                             capture_output=True, text=True, timeout=60)
        check(out.returncode == 0 and sorted(os.listdir(outdir)) == ["seq-00000001", "seq-00000002"],
              "palvol record wrote 2 captures: %s" % out.stdout.split())
        def volume(capture):
            r = subprocess.run([PALVOL, "measure", "--json", "--method", "heightmap", capture], capture_output=True, text=True,
                               timeout=60)
            return json.loads(r.stdout)["methods"]["heightmap"]["volume_m3"]
        source_volume = volume(rec)
        check(all(volume(os.path.join(outdir, k)) == source_volume for k in ("seq-00000001", "seq-00000002")),
              "the recorded captures measure exactly as the source capture (%.6f m3)" % source_volume)
        out = subprocess.run([PALVOL, "record", "--config", cfg, "--out", outdir, "--count", "0"], capture_output=True,
                             text=True, timeout=60)
        check(out.returncode == 2 and "--count" in out.stderr, "palvol record --count 0 refused, naming the option")
    finally:
        if d.proc.poll() is None:
            d.stop()


try:
    t0 = time.monotonic()
    {"tcp": scenario_tcp, "restart": scenario_restart, "config": scenario_config, "sighup": scenario_sighup,
     "rtu": scenario_rtu, "replay": scenario_replay, "access": scenario_access,
     "siege": scenario_siege}[SCENARIO]()
    print("palvold %s: ok (%.1f s)" % (SCENARIO, time.monotonic() - t0))
finally:
    if os.path.exists(os.path.join(WORK, "palvold.log")) and os.environ.get("PALVOLD_TEST_LOG"):
        print(open(os.path.join(WORK, "palvold.log")).read())
    shutil.rmtree(WORK, ignore_errors=True)
