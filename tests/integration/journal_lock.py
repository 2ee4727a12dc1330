#!/usr/bin/python3
"""One palvold per journal: a second palvold on the same configuration refuses (exit 1, the lock
file and the first's pid named) before it reads the journal, whose files stay byte for byte as
they were; after the first is killed with SIGKILL its lock file stays, and a new palvold starts
on it (the kernel dropped the lock).

usage: journal_lock.py BUILD_DIR SOURCE_DIR
"""
import glob
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from palvold_harness import AVAILABLE, SEQ, STATUS, Palvold, Plc, u32, write_config  # noqa: E402

BUILD, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
WORK = tempfile.mkdtemp(prefix="palvol-lock-")
JOURNAL = os.path.join(WORK, "journal.bin")
LOCK = JOURNAL + ".lock"


def check(cond, what):
    if not cond:
        raise AssertionError(what)
    print("  ok:", what)


def digests():
    """Every file of the journal (the journal, its sequence mark, rotated files) by its SHA-256."""
    return {p: hashlib.sha256(open(p, "rb").read()).hexdigest() for p in sorted(glob.glob(JOURNAL + "*")) if p != LOCK}


def main():
    config = write_config(WORK, SRC, "palvold.toml")
    first = Palvold(BUILD, config, WORK)
    second_first = None
    try:
        plc = Plc(first.wait_running())
        check(plc.trigger(), "the first palvold takes a trigger")
        regs = plc.wait(lambda r: r[STATUS] & AVAILABLE, 30, "a result")
        plc.close()
        check(u32(regs, SEQ) == 1, "result 1 is published (and so journaled)")
        check(open(LOCK).read() == "%d\n" % first.proc.pid, "the lock file holds the first palvold's pid")
        before = digests()
        check(JOURNAL in before and os.path.getsize(JOURNAL) > 0, "the journal has records")

        second = subprocess.run([os.path.join(BUILD, "daemon", "palvold"), "--config", config], capture_output=True,
                                text=True, timeout=30)
        out = second.stdout + second.stderr
        print(out.strip())
        check(second.returncode == 1, "the second palvold exits 1 (got %d)" % second.returncode)
        check(LOCK in out and "(pid %d)" % first.proc.pid in out, "its refusal names the lock file and the holder's pid")
        check("records, last sequence" not in out, "it did not read the journal")
        check(digests() == before, "the journal's files are byte for byte as before")
        check(first.proc.poll() is None, "the first palvold still runs")

        check(first.kill(signal.SIGKILL) == -signal.SIGKILL, "the first palvold is killed with SIGKILL")
        check(open(LOCK).read() == "%d\n" % first.proc.pid, "its lock file stays behind")
        second_first = Palvold(BUILD, config, WORK)
        second_first.wait_running()
        check(True, "a new palvold starts on the stale lock file")
        check(open(LOCK).read() == "%d\n" % second_first.proc.pid, "and writes its own pid into it")
        check(second_first.kill(signal.SIGTERM) == 0, "it stops cleanly on SIGTERM")
    finally:
        for p in (first, second_first):
            if p is not None and p.proc.poll() is None:
                p.kill(signal.SIGKILL)
    shutil.rmtree(WORK)
    print("journal_lock: OK")


if __name__ == "__main__":
    main()
