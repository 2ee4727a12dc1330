#!/usr/bin/python3
"""Power cuts lose nothing: palvold on the simulated arch, passes every 0.5 s and on the PLC's
trigger, is killed with SIGKILL at random moments (seeded), over and over, while a pymodbus client
reads and acknowledges results as a PLC would. After every cut the journal must read whole, and:

- sequence numbers only increase, and a number never stands for two different results (the values
  a number had when first seen on Modbus are the values published and journaled under it later);
- every result seen on Modbus before the cut is in the journal (the current file or a rotated one);
- an acknowledgement stays taken: once registers 21-22 (last acknowledged) show it, as a PLC waits
  for (docs/modbus.md), the journal says so after every cut, and so do registers 21-22 after the
  restart, and that result is never published again.

usage: power_cut.py BUILD_DIR SOURCE_DIR [--cycles N] [--seed S]
  PALVOL_POWER_CUT_CYCLES  cycles when --cycles is not given (default 40, the CI run; hundreds for a soak)
  PALVOL_POWER_CUT_SEED    seed when --seed is not given (default: from the time; printed, to rerun a failure)
"""
import argparse
import os
import random
import shutil
import signal
import sys
import tempfile
import threading
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from palvold_harness import LAST_ACKED, READY, STATUS, Palvold, Plc, journal_files, journal_results, published, u32, \
    write_config  # noqa: E402

KEEP = 100  # rotated files kept: the whole run's history stays readable


class Failure(AssertionError):
    pass


def check(cond, what):
    if not cond:
        raise Failure(what)


class Books:
    """What the PLC saw and took, checked against the journal after every cut."""

    def __init__(self):
        self.seen = {}  # sequence -> values when first seen on Modbus
        self.sent = set()  # acknowledgements palvold answered
        self.acked = set()  # ... that registers 21-22 then showed taken
        self.max_seen = 0

    def taken(self, last_acked):
        self.acked.update(s for s in self.sent if s <= last_acked)

    def published(self, seq, values):
        check(seq not in self.acked, "result %d was acknowledged, yet it is published again" % seq)
        if seq in self.seen:
            check(self.seen[seq] == values, "sequence %d published as %s, first seen as %s" % (seq, values, self.seen[seq]))
            return False
        check(seq > self.max_seen, "new sequence %d is not above the highest seen, %d" % (seq, self.max_seen))
        self.seen[seq] = values
        self.max_seen = seq
        return True

    def check_journal(self, palvol, journal):
        if not os.path.exists(journal):
            # Cut during the first start-up, before palvold created its journal: nothing can have been published.
            check(not self.seen and not self.acked, "results were seen on Modbus but there is no journal")
            return 0
        files = journal_files(journal, KEEP)
        firsts, values_of = [], {}
        for path in files:
            rows, _ = journal_results(palvol, path)
            for seq, values, _ in rows:
                if seq in values_of:
                    check(values_of[seq] == values,
                          "%s: sequence %d journaled as %s and as %s" % (path, seq, values, values_of[seq]))
                else:
                    values_of[seq] = values
                    firsts.append(seq)
        check(firsts == sorted(firsts) and len(set(firsts)) == len(firsts), "journaled sequence numbers only increase")
        # With every rotated file kept the whole history is there; if some fell off, what is left.
        oldest = min(firsts) if len(files) >= KEEP + 1 and firsts else 0
        for seq, values in self.seen.items():
            if seq < oldest:
                continue
            check(seq in values_of, "result %d was seen on Modbus but is not in the journal" % seq)
            check(values_of[seq] == values, "result %d: journal %s, Modbus %s" % (seq, values_of[seq], values))
        rows, last_acked = journal_results(palvol, journal)
        top = max(self.acked, default=0)
        check(last_acked >= top, "the journal's last acknowledged %d is below the last taken, %d" % (last_acked, top))
        check(all(ack for seq, _, ack in rows if seq in self.acked), "every taken result is acknowledged in the journal")
        return len(values_of)


def run_cycle(rng, build, cfg, work, books, stats):
    d = Palvold(build, cfg, work)
    t_cut = rng.uniform(0.0, 0.6) if rng.random() < 0.15 else None
    if t_cut is not None:  # a cut during start-up: reading the journal, finishing a rotation, the first records
        time.sleep(t_cut)
        d.kill(signal.SIGKILL)
        stats["cut at start"] += 1
        return
    t0 = time.monotonic()
    try:
        port = d.wait_running()
    except AssertionError:
        d.kill(signal.SIGKILL)
        raise Failure("palvold did not start after the cut:\n" + d.text())
    stats["start s"] += time.monotonic() - t0
    plc = Plc(port)
    # The cut comes from another thread at a random moment of the daemon's own cycle (passes every
    # 0.5 s, renders, the pipeline, journal writes), also in the middle of a request.
    killer = threading.Timer(rng.uniform(0.1, 1.5), lambda: d.proc.send_signal(signal.SIGKILL))
    killer.start()
    try:
        watch(rng, d, plc, books, stats)
    finally:
        killer.join()
        plc.close()
        d.kill(signal.SIGKILL)


def watch(rng, d, plc, books, stats):
    """The PLC's side until the cut: reads, checks, triggers and acknowledges."""
    first = True
    while d.proc.poll() is None:
        regs = plc.read()
        if regs is None:
            break
        if first:
            top = max(books.acked, default=0)
            check(u32(regs, LAST_ACKED) >= top, "after the restart register 21 says %d, below the last taken %d" %
                  (u32(regs, LAST_ACKED), top))
            first = False
        books.taken(u32(regs, LAST_ACKED))
        p = published(regs)
        if p is not None:
            if books.published(*p):
                stats["results"] += 1
            if rng.random() < 0.15 and plc.ack(p[0]):
                books.sent.add(p[0])
        elif regs[STATUS] & READY and rng.random() < 0.6:
            plc.trigger()
        time.sleep(rng.uniform(0.0, 0.04))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("source")
    ap.add_argument("--cycles", type=int, default=int(os.environ.get("PALVOL_POWER_CUT_CYCLES", "40")))
    ap.add_argument("--seed", type=int, default=int(os.environ.get("PALVOL_POWER_CUT_SEED", str(int(time.time()) % 1000000))))
    a = ap.parse_args()
    build, src = os.path.abspath(a.build), os.path.abspath(a.source)
    palvol = os.path.join(build, "daemon", "palvol")
    print("power_cut: seed %d, %d cycles (rerun: power_cut.py %s %s --seed %d --cycles %d)" % (a.seed, a.cycles, build, src,
                                                                                              a.seed, a.cycles))
    rng = random.Random(a.seed)
    work = tempfile.mkdtemp(prefix="palvol-power-cut-")
    journal = os.path.join(work, "journal.bin")
    # 2 KiB journals (32 records) rotate every dozen passes or so, so cuts land in rotations too.
    cfg = write_config(work, src, "power-cut.toml", interval="0.5", depth="4", max_bytes="2048", keep_files=str(KEEP))
    books = Books()
    stats = {"cut at start": 0, "results": 0, "start s": 0.0}
    t0 = time.monotonic()
    try:
        for n in range(a.cycles):
            try:
                run_cycle(rng, build, cfg, work, books, stats)
                journaled = books.check_journal(palvol, journal)
            except Failure as e:
                print("power_cut: cycle %d of %d (seed %d): %s" % (n + 1, a.cycles, a.seed, e))
                sys.exit(1)
        rotated = len(journal_files(journal, KEEP)) - 1
    finally:
        shutil.rmtree(work, ignore_errors=True)
    up = a.cycles - stats["cut at start"]
    print("power_cut: ok: %d SIGKILLs (%d during start-up), %d results seen on Modbus, %d acknowledged (%d more answered, "
          "cut before registers 21-22 showed them), %d journaled, %d rotated files, mean start %.2f s, %.1f s in all" %
          (a.cycles, stats["cut at start"], stats["results"], len(books.acked), len(books.sent - books.acked), journaled, rotated,
           stats["start s"] / max(up, 1), time.monotonic() - t0))


if __name__ == "__main__":
    main()
