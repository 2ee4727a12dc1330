#!/usr/bin/python3
"""Storage and clock faults through the real daemon: palvold on the simulated arch under
LD_PRELOAD of tests/emul/fault_fs.cpp, which a control file switches while it runs. Each scenario
asserts what palvold reports (fault code on Modbus, the log line), that it recovers by itself when
the fault clears, and that no result is lost or changes its values.

usage: faults.py SCENARIO BUILD_DIR SOURCE_DIR FAULT_FS_LIBRARY
scenarios: disk-full (ENOSPC), read-only (EROFS), clock (CLOCK_REALTIME stepped)
"""
import os
import re
import shutil
import signal
import sys
import tempfile
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from palvold_harness import AVAILABLE, FAULT, FAULT_BIT, HEARTBEAT, LAST_ACKED, READY, SEQ, STATUS, Palvold, Plc, \
    journal_results, published, u32, write_config  # noqa: E402

SCENARIO, BUILD, SRC, SHIM = sys.argv[1], os.path.abspath(sys.argv[2]), os.path.abspath(sys.argv[3]), sys.argv[4]
PALVOL = os.path.join(BUILD, "daemon", "palvol")
WORK = tempfile.mkdtemp(prefix="palvol-faults-")
CONTROL = os.path.join(WORK, "faults")
JOURNAL = os.path.join(WORK, "journal.bin")
STARTED = []  # every palvold started, stopped at the end whatever happened


def check(cond, what):
    if not cond:
        raise AssertionError(what)
    print("  ok:", what)


def set_fault(text):
    with open(CONTROL + ".tmp", "w") as f:
        f.write(text)
    os.replace(CONTROL + ".tmp", CONTROL)


def start(cfg):
    d = Palvold(BUILD, cfg, WORK, env={"LD_PRELOAD": SHIM, "PALVOL_FAULT_CONTROL": CONTROL,
                                       "PALVOL_FAULT_PREFIX": os.path.join(WORK, "journal.bin")})
    STARTED.append(d)
    return d, Plc(d.wait_running())


def next_result(plc, after, what):
    """Triggers a pass and waits for the result after sequence `after`: (sequence, values)."""
    check(plc.trigger(), "trigger for " + what)
    regs = plc.wait(lambda r: published(r) is not None and u32(r, SEQ) > after, 15, what)
    return published(regs)


def journaled(seq):
    rows, last_acked = journal_results(PALVOL, JOURNAL)
    return [v for s, v, _ in rows if s == seq], last_acked


def storage(errno_name, text):
    set_fault("")
    cfg = write_config(WORK, SRC, "storage.toml")
    d, plc = start(cfg)
    s1, v1 = next_result(plc, 0, "result 1")
    check(plc.ack(s1), "result %d acknowledged" % s1)
    s2, v2 = next_result(plc, s1, "result 2")

    for call in ("write", "fsync"):
        set_fault("%s=%s" % (call, errno_name))
        check(plc.trigger(), "trigger with %s failing (%s)" % (call, errno_name))
        regs = plc.wait(lambda r: r[STATUS] & FAULT_BIT, 10, "fault 4")
        check(regs[FAULT] == 4 and u32(regs, SEQ) == s2 and regs[STATUS] & AVAILABLE,
              "%s %s: fault 4 (journal failed); result %d stays published, nothing unjournaled is" % (call, errno_name, s2))
        line = "%s failed: %s" % (call, text)
        check(d.wait_log(re.escape(line) + r" \(logged once until a record is written again\)", 5) is not None,
              "the log says: journal: ...: %s (logged once until a record is written again)" % line)
        # The fault has no standing cause to check: it clears at the retry, and the next pass
        # tries the journal again (and fails again while the disk does).
        regs = plc.wait(lambda r: not r[STATUS] & FAULT_BIT, 3, "the fault's retry")
        check(regs[FAULT] == 0 and regs[STATUS] & READY, "fault 4 clears by itself at the retry")
        set_fault("")
        check(plc.ack(s2), "the fault gone, result %d acknowledged" % s2)
        check(d.wait_log(r"records are written again", 5) is not None, "the log says: records are written again")
        s, v = next_result(plc, s2, "the result after the %s fault" % call)
        check(s == s2 + 1, "the failed passes burned no number: the next result is %d" % s)
        s2, v2 = s, v
    c = journaled(s2)[0]
    check(c == [v2], "result %d is journaled once, with the values published: %s" % (s2, c))

    # A restart (a cut) after the faults: the unacknowledged result comes back as it was seen.
    plc.close()
    d.kill(signal.SIGKILL)
    d, plc = start(cfg)
    regs = plc.read()
    check(published(regs) == (s2, v2) and u32(regs, LAST_ACKED) == s2 - 1,
          "after a SIGKILL result %d is published again with the same values, %d stays acknowledged" % (s2, s2 - 1))
    for seq in range(1, s2 + 1):
        check(len(journaled(seq)[0]) == 1, "result %d journaled once" % seq)
    check(journaled(0)[1] == s2 - 1, "the journal: last acknowledged %d" % (s2 - 1))
    plc.close()
    d.kill(signal.SIGTERM)


def scenario_clock():
    set_fault("realtime_offset_s=0")
    cfg = write_config(WORK, SRC, "clock.toml")
    d, plc = start(cfg)
    times = {}
    s, v = next_result(plc, 0, "result 1")
    times[s] = (v[7], time.time())
    plc.ack(s)
    for offset in (3600, -7200):
        set_fault("realtime_offset_s=%d" % offset)
        # Heartbeat, pass timing and fault retries run on CLOCK_MONOTONIC: a step does not touch them.
        h0, t0 = plc.read()[HEARTBEAT], time.monotonic()
        time.sleep(2.2)
        h1, dt = plc.read()[HEARTBEAT], time.monotonic() - t0
        beats = (h1 - h0) % 65536
        check(abs(beats - dt) <= 1.01, "wall clock stepped by %+d s: the heartbeat still counts seconds (%d in %.1f s)" %
              (offset, beats, dt))
        t_trigger = time.monotonic()
        s2, v = next_result(plc, s, "result after a %+d s step" % offset)
        took = time.monotonic() - t_trigger
        check(s2 == s + 1 and took < 5, "the next pass is measured as usual (%.2f s), sequence %d" % (took, s2))
        regs = plc.read()
        check(regs[FAULT] == 0, "no fault")
        now = time.time() + offset
        check(abs(v[7] - now) <= 3, "its result time is the stepped wall clock: %d, expected %d" % (v[7], now))
        times[s2] = (v[7], time.time())
        check(plc.ack(s2), "acknowledged")
        s = s2
    rows, last_acked = journal_results(PALVOL, JOURNAL)
    for seq, (secs, _) in times.items():
        check([r[1][7] for r in rows if r[0] == seq] == [secs], "journal: result %d's time is the one published (%d)" %
              (seq, secs))
    check(last_acked == s and [r[0] for r in rows] == sorted(times),
          "journal: sequences 1..%d in order, all acknowledged, though the times went back" % s)
    plc.close()
    d.kill(signal.SIGTERM)


try:
    t0 = time.monotonic()
    {"disk-full": lambda: storage("ENOSPC", "No space left on device"),
     "read-only": lambda: storage("EROFS", "Read-only file system"),
     "clock": scenario_clock}[SCENARIO]()
    print("faults %s: ok (%.1f s)" % (SCENARIO, time.monotonic() - t0))
finally:
    for daemon in STARTED:
        daemon.kill(signal.SIGKILL)
    shutil.rmtree(WORK, ignore_errors=True)
