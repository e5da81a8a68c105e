#!/usr/bin/env python3
"""Plots relative squared error against iterations (log scale) from a CSV of
bench/validate_ml into a PNG, with nothing but the standard library."""
import csv, math, struct, sys, zlib

def write_png(path, w, h, rows):
    raw = b"".join(b"\x00" + bytes(r) for r in rows)
    def chunk(t, d):
        c = struct.pack(">I", len(d)) + t + d
        return c + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))

def main(src, dst):
    it, err = [], []
    for row in csv.DictReader(open(src)):
        it.append(int(row["iteration"])); err.append(float(row["relative_squared_error"]))
    W, H, m = 640, 400, 50
    img = [[255] * (3 * W) for _ in range(H)]
    def put(x, y, c):
        if 0 <= x < W and 0 <= y < H:
            img[y][3 * x:3 * x + 3] = c
    lo, hi = math.floor(math.log10(min(err))), math.ceil(math.log10(max(err)))
    X = lambda i: m + int((W - 2 * m) * (i - 1) / max(1, it[-1] - 1))
    Y = lambda e: H - m - int((H - 2 * m) * (math.log10(e) - lo) / (hi - lo))
    for d in range(lo, hi + 1):  # decade grid lines
        for x in range(m, W - m):
            put(x, Y(10.0 ** d), (200, 200, 200))
    for x in range(m, W - m): put(x, H - m, (0, 0, 0))
    for y in range(m, H - m): put(m, y, (0, 0, 0))
    for k in range(1, len(it)):
        x0, y0, x1, y1 = X(it[k - 1]), Y(err[k - 1]), X(it[k]), Y(err[k])
        n = max(abs(x1 - x0), abs(y1 - y0), 1)
        for s in range(n + 1):
            for t in (-1, 0, 1):
                put(x0 + (x1 - x0) * s // n, y0 + (y1 - y0) * s // n + t, (200, 30, 30))
    write_png(dst, W, H, img)

if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
