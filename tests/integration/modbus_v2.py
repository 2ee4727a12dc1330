#!/usr/bin/python3
"""Map v2 (docs/modbus.md) against the real palvold on the simulated arch on 127.0.0.1, driven by
Debian's pymodbus and mbpoll: the load ID round trip (holding registers, the result's input
registers, `palvol journal export --csv`), function 43, an unsupported function answered with
exception 1 on a connection that stays, a refused trigger during a fault and an overrun (status
bit, reason, log line, journal event).

usage: modbus_v2.py SCENARIO BUILD_DIR SOURCE_DIR    scenarios: load-id, refused, overrun
"""
import csv
import io
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time

from pymodbus.mei_message import ReadDeviceInformationRequest  # Debian's 3.0: no read_device_information() yet

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from palvold_harness import AVAILABLE, FAULT, FAULT_BIT, OVERRUN, OVERRUNS, SEQ, STATUS, TIME, Palvold, Plc, u32, \
    write_config  # noqa: E402

SCENARIO, BUILD, SRC = sys.argv[1], os.path.abspath(sys.argv[2]), os.path.abspath(sys.argv[3])
PALVOL = os.path.join(BUILD, "daemon", "palvol")
WORK = tempfile.mkdtemp(prefix="palvol-modbus-v2-")
JOURNAL = os.path.join(WORK, "journal.bin")
# Map v2's registers (docs/modbus.md), 0-based.
N_INPUT, TRIGGERS, REFUSAL, LOAD_ID, TIME_MS, MAP_VERSION, SOFTWARE_VERSION = 65, 23, 24, 25, 43, 64, 61
REFUSED = 1 << 8


def check(cond, what):
    if not cond:
        raise AssertionError(what)
    print("  ok:", what)


def id_registers(text):
    """The registers of a load ID as docs/modbus.md gives them: 2 characters each, high byte first, NUL-padded."""
    b = text.encode("ascii").ljust(20, b"\0")
    return [(b[i] << 8) | b[i + 1] for i in range(0, 20, 2)]


def version():
    """kVersion from the generated palvol/base/version.hpp: what the build says, not what palvold says."""
    with open(os.path.join(BUILD, "base", "include", "palvol", "base", "version.hpp")) as f:
        return re.search(r'kVersion = "([^"]+)"', f.read()).group(1)


def read_all(plc):
    r = plc.c.read_input_registers(0, N_INPUT, slave=1)
    check(not r.isError(), "the whole input map, 65 registers, is one read")
    return r.registers


def wait(plc, cond, timeout, what):
    """The whole map once `cond` holds of it (the harness's Plc.wait reads map 1's 23 registers)."""
    end = time.monotonic() + timeout
    regs = None
    while time.monotonic() < end:
        r = plc.c.read_input_registers(0, N_INPUT, slave=1)
        regs = None if r.isError() else r.registers
        if regs is not None and cond(regs):
            return regs
        time.sleep(0.02)
    raise AssertionError("timeout waiting for %s: %s" % (what, regs))


def export_rows():
    out = subprocess.run([PALVOL, "journal", "export", "--csv", JOURNAL], capture_output=True, text=True, timeout=30)
    check(out.returncode == 0, "palvol journal export --csv exits 0: %s" % out.stderr)
    return list(csv.DictReader(io.StringIO(out.stdout)))


def journal_show():
    out = subprocess.run([PALVOL, "journal", "show", JOURNAL], capture_output=True, text=True, timeout=30)
    check(out.returncode == 0, "palvol journal show exits 0: %s" % out.stderr)
    return out.stdout


def raw_request(sock, pdu, tid=9):
    """One Modbus TCP request on a raw socket; the reply's PDU."""
    sock.sendall(struct.pack(">HHHB", tid, 0, len(pdu) + 1, 1) + pdu)
    head = sock.recv(7, socket.MSG_WAITALL)
    t, proto, length, unit = struct.unpack(">HHHB", head)
    check(t == tid and proto == 0 and unit == 1, "a whole reply to transaction %d" % tid)
    return sock.recv(length - 1, socket.MSG_WAITALL)


def load_id(d, plc):
    text = 'PAL-0042/"x",y'  # a quote and a comma: the CSV must quote it
    regs = id_registers(text)
    check(not plc.c.write_registers(3, regs[:7], slave=1).isError(), "load ID written at holding 3 (7 registers, 14 characters)")
    back = plc.c.read_holding_registers(3, 10, slave=1).registers
    check(back == regs, "holding 3-12 read the ID back, NUL-padded: %s" % back)
    # mbpoll, an independent client, reads the same registers.
    out = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(d.port), "-a", "1", "-0", "-1", "-t", "4", "-r", "3", "-c", "7",
                          "127.0.0.1"], capture_output=True, text=True, timeout=10)
    seen = [int(v) for v in re.findall(r"^\[\d+\]:\s+(-?\d+)", out.stdout, re.M)]
    check([v & 0xFFFF for v in seen] == regs[:7], "mbpoll reads the load ID registers: %s" % seen)
    bad = plc.c.write_registers(3, [0x410A], slave=1)  # "A" and a line feed
    check(bad.isError() and bad.exception_code == 3, "a control character is refused with exception 3")
    check(plc.c.read_holding_registers(3, 10, slave=1).registers == regs, "... and the ID stays as it was")

    before = read_all(plc)
    check(plc.trigger(), "software trigger")
    regs_in = wait(plc, lambda r: r[STATUS] & AVAILABLE, 20, "the result")
    check(regs_in[TRIGGERS] == (before[TRIGGERS] + 1) & 0xFFFF, "the trigger counted once")
    check(regs_in[LOAD_ID:LOAD_ID + 10] == regs, "the result carries the load ID (input 25-34)")
    check(plc.c.read_holding_registers(3, 10, slave=1).registers == [0] * 10, "the ID taken: holding 3-12 read empty")
    ms = sum(regs_in[TIME_MS + i] << (48 - 16 * i) for i in range(4))
    check(ms // 1000 == u32(regs_in, TIME), "result time in ms (43-46) is the seconds' moment (17-18): %d" % ms)
    check(regs_in[35] == 0x8000, "speed: not measured (0x8000), the pallet stands")
    check(regs_in[MAP_VERSION] == 2, "map version 2")
    major, minor, patch = (int(x) for x in version().split("."))
    check(regs_in[SOFTWARE_VERSION:SOFTWARE_VERSION + 3] == [major, minor, patch], "software version = kVersion")
    seq = u32(regs_in, SEQ)
    check(plc.ack(seq), "acknowledged")
    wait(plc, lambda r: u32(r, 21) == seq, 10, "the acknowledgement applied")

    rows = export_rows()
    row = [r for r in rows if int(r["sequence"]) == seq]
    check(len(row) == 1 and row[0]["load_id"] == text, "the journal's CSV has the load ID: %s" % row)
    check(int(row[0]["trigger_count"]) == regs_in[TRIGGERS], "... and the trigger count")
    check(list(rows[0].keys())[:14] == ["sequence", "time_utc", "volume_cm3", "length_mm", "width_mm", "height_mm", "valid",
                                        "quality", "method", "compute_ms", "calibration_id", "acknowledged", "drift_camera",
                                        "drift_mm"], "the old columns first, where they were")

    # Function 43: basic objects through pymodbus's own request (its decoder checks the framing), and the connection still usable.
    info = plc.c.execute(ReadDeviceInformationRequest(read_code=1, object_id=0, unit=1))
    check(not info.isError(), "read device identification answered: %s" % info)
    check(info.information.get(0) == b"palvol" and info.information.get(1) == b"palvold", "vendor and product code")
    check(info.information.get(2) == version().encode(), "MajorMinorRevision is kVersion: %s" % info.information.get(2))
    ext = plc.c.execute(ReadDeviceInformationRequest(read_code=4, object_id=0x80, unit=1))
    check(not ext.isError() and re.match(rb"crc32=[0-9a-f]{8} commit=", ext.information.get(0x80, b"")),
          "object 0x80: the software checksum and commit: %s" % ext.information)
    crc = "%08x" % u32(read_all(plc), 59)
    check(ext.information[0x80].startswith(b"crc32=" + crc.encode()), "... the checksum of registers 59-60")
    check(re.search(r"software checksum %s" % crc, d.text()) is not None, "... and of the start's log line")
    check(len(read_all(plc)) == N_INPUT, "the same connection reads on after function 43")

    # An unsupported function (diagnostics, echo): exception 1, and the connection stays.
    with socket.create_connection(("127.0.0.1", d.port), timeout=5) as s:
        check(raw_request(s, bytes([0x08, 0, 0, 0x12, 0x34])) == bytes([0x88, 1]), "function 8: exception 1")
        pdu = raw_request(s, bytes([0x04, 0, 0, 0, 1]), tid=10)
        check(pdu[0] == 0x04 and pdu[1] == 2, "the connection answers the next read")


def refused(d, plc):
    cal = os.path.join(WORK, "calibration.toml")
    os.rename(cal, cal + ".away")
    wait(plc, lambda r: r[STATUS] & FAULT_BIT and r[FAULT] == 3, 10, "fault 3 (calibration missing)")
    check(not plc.c.write_registers(3, id_registers("GONE-7"), slave=1).isError(), "load ID written")
    before = read_all(plc)[TRIGGERS]
    check(plc.trigger(), "trigger during the fault: the write is answered")
    r = wait(plc, lambda r: r[TRIGGERS] == before + 1, 10, "the trigger counted")
    check(r[STATUS] & REFUSED and r[REFUSAL] == 1, "status bit 8 and reason 1 (fault)")
    d.wait_log(r'trigger %d refused \(fault\), load ID "GONE-7": fault 3 \(calibration-missing\)' % (before + 1), 5)
    check(True, "the refusal logged with its load ID")
    show = journal_show()
    check(re.search(r'event\s+trigger %d refused \(fault\).*fault 3\s+id "GONE-7"' % (before + 1), show) is not None,
          "the refusal journaled as an event: %s" % show)
    os.rename(cal + ".away", cal)
    wait(plc, lambda r: not r[STATUS] & FAULT_BIT, 10, "the fault cleared")
    check(plc.trigger(), "trigger after the fault")
    r = wait(plc, lambda r: r[STATUS] & AVAILABLE, 20, "the result")
    check(not r[STATUS] & REFUSED and r[REFUSAL] == 0, "a trigger taken clears the refusal")


def overrun(d, plc):
    check(plc.trigger(), "trigger 1")
    wait(plc, lambda r: r[STATUS] & AVAILABLE, 20, "result 1, not acknowledged: the queue (depth 1) is full")
    check(not plc.c.write_registers(3, id_registers("LATE"), slave=1).isError(), "load ID written")
    before = read_all(plc)[TRIGGERS]
    check(plc.trigger(), "trigger 2")
    r = wait(plc, lambda r: r[TRIGGERS] == before + 1, 10, "trigger 2 counted")
    check(r[STATUS] & REFUSED and r[REFUSAL] == 3, "refused: reason 3 (queue full)")
    check(r[STATUS] & OVERRUN and r[OVERRUNS] == 1, "overrun flag and count 1")
    d.wait_log(r'overrun 1: trigger %d refused \(queue-full\), load ID "LATE"' % (before + 1), 5)
    check(True, "the overrun logged")
    check(re.search(r'event\s+trigger %d refused \(queue-full\).*id "LATE"' % (before + 1), journal_show()) is not None,
          "the overrun journaled as an event")
    check(not plc.c.write_register(0, 2, slave=1).isError(), "clear fault")
    wait(plc, lambda r: not r[STATUS] & (REFUSED | OVERRUN), 10, "clear fault clears both flags")


def main():
    d = None
    try:
        cfg = write_config(WORK, SRC, "palvold.toml", depth="1" if SCENARIO == "overrun" else "4")
        d = Palvold(BUILD, cfg, WORK)
        plc = Plc(d.wait_running())
        {"load-id": load_id, "refused": refused, "overrun": overrun}[SCENARIO](d, plc)
        plc.close()
        check(d.kill(signal.SIGTERM) == 0, "palvold stops cleanly")
        print("modbus_v2 %s: PASS" % SCENARIO)
    except BaseException:
        if d is not None:
            d.kill(signal.SIGKILL)
            print(d.text()[-4000:])
        raise
    finally:
        shutil.rmtree(WORK, ignore_errors=True)


if __name__ == "__main__":
    main()
