#!/usr/bin/env python3
"""Writes the seeds no repository file gives: journals (fuzz_journal's input: a flag byte, an
optional 12-byte sequence mark, the records; tests/fuzz/fuzz_journal.cpp) and PNGs of the kinds
the simulator does not write (palette, 1-bit grey, RGBA 16-bit, interlaced-flag, a header that
declares 2^31 pixels). Run from tests/fuzz: python3 make_seeds.py"""
import struct
import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent
MAGIC = 0x314A5650


def record(kind, seq, time_ns=1_700_000_000_000_000_000, volume=67500, lwh=(775, 320, 400), valid=1, method=2,
           reasons=0, compute=98, calibration=0xDEADBEEF, last_acked=0, drift_camera=0, drift=0, flags=0):
    body = struct.pack("<IBB2xIqIHHHBBIHxxIIBxH", MAGIC, kind, flags, seq, time_ns, volume, *lwh, valid, method, reasons,
                       compute, calibration, last_acked, drift_camera, drift)
    return sealed(body)


def sealed(body):
    body = body.ljust(60, b"\0")
    return body + struct.pack("<I", zlib.crc32(body))


def extended(seq, load_id):
    """A result flagged as followed by its extension (kind 4: load ID, placement, legal verdict), as palvold writes them."""
    ext = struct.pack("<IBxBxI20shhhhhhhhIHHHH", MAGIC, 4, 1, seq, load_id.encode(), -32768, 12, -7, 35, 0, 25, 0, 3,
                      40 + seq, 0, 775, 320, 400)
    return record(1, seq, flags=1) + sealed(ext)


def event(seq, reason, fault, triggers, load_id):
    """A refused trigger (kind 5)."""
    return sealed(struct.pack("<IBBHIqI20sI", MAGIC, 5, reason, fault, seq, 1_700_000_000_000_000_000, triggers,
                              load_id.encode(), seq))


def mark(reserved):
    head = b"PVS1" + struct.pack("<I", reserved)
    return head + struct.pack("<I", zlib.crc32(head))


def journals():
    out = HERE / "corpus" / "fuzz_journal"
    out.mkdir(parents=True, exist_ok=True)
    results = [record(1, s) for s in range(1, 5)]
    ack = record(2, 2)
    checkpoint = record(3, 4, last_acked=2)
    (out / "results-acks.bin").write_bytes(b"\x00" + b"".join(results) + ack)
    (out / "checkpoint-pending.bin").write_bytes(b"\x00" + checkpoint + results[2] + results[3] + record(1, 5))
    (out / "torn-tail.bin").write_bytes(b"\x00" + results[0] + results[1][:37])
    bad = bytearray(results[1])
    bad[20] ^= 0xFF
    (out / "bad-checksum.bin").write_bytes(b"\x00" + results[0] + bytes(bad) + results[2])
    (out / "with-mark.bin").write_bytes(b"\x06" + mark(1000) + b"".join(results))
    (out / "mark-above-corrupt.bin").write_bytes(b"\x06" + mark(2000) + results[0] + bytes(bad))
    pairs = [extended(s, "PAL-%04d" % s) for s in range(1, 4)]
    (out / "extended-events.bin").write_bytes(b"\x00" + pairs[0] + ack + event(2, 1, 3, 7, "GONE") + pairs[1] + pairs[2] +
                                              event(3, 3, 0, 9, "LATE"))
    (out / "torn-pair.bin").write_bytes(b"\x00" + pairs[0] + pairs[1][:64 + 20])
    (out / "old-then-extended.bin").write_bytes(b"\x00" + results[0] + pairs[1])
    (out / "empty.bin").write_bytes(b"\x00")
    (out / "not-a-journal.bin").write_bytes(b"\x00" + b"[journal]\npath = 1\n")


def chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png(width, height, depth, colour, rows, interlace=0, extra=b"", idat=None):
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, interlace)
    raw = b"".join(b"\0" + r for r in rows)
    data = zlib.compress(raw) if idat is None else idat
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + extra + chunk(b"IDAT", data) + chunk(b"IEND", b"")


def pngs():
    out = HERE / "corpus" / "fuzz_png"
    w, h = 8, 6
    (out / "grey1.png").write_bytes(png(w, h, 1, 0, [bytes([0b10101010]) for _ in range(h)]))
    palette = chunk(b"PLTE", bytes([0, 0, 0, 255, 0, 0, 0, 255, 0, 0, 0, 255])) + chunk(b"tRNS", b"\xff\x80")
    (out / "palette.png").write_bytes(png(w, h, 8, 3, [bytes(i % 4 for i in range(w)) for _ in range(h)], extra=palette))
    (out / "rgba16.png").write_bytes(png(w, h, 16, 6, [bytes(range(8 * w)) for _ in range(h)]))
    (out / "grey16-interlaced.png").write_bytes(png(w, h, 16, 0, [bytes(2 * w) for _ in range(h)], interlace=1,
                                                    idat=zlib.compress(bytes(200))))
    # 131072 x 16384 16-bit grey = 2^31 pixels, 4 GiB of rows, in a file of under 100 bytes.
    (out / "huge-header.png").write_bytes(png(131072, 16384, 16, 0, [], idat=zlib.compress(bytes(64))))


if __name__ == "__main__":
    journals()
    pngs()
