"""The compressor of a stored record's columns: zlib against zstandard and blosc2.

    python benchmarks/bench_codec.py [--repeat 5]

A record's tables are stored as integer residuals, zig-zagged, narrowed and byte-shuffled
column by column (bumpyline.codec), then compressed as one body.  This script makes the
bodies of real records (2D and 3D runs at the points the sweeps and figures visit, 40 to
2000 line balls, and a long run merged to the store's limit) and times each compressor on
them: the bytes stored, and the encode and decode time (medians of --repeat, CPU time).
blosc2 is also tried with its own byte shuffle on top (typesize 2 and 8), to see whether
the codec's shuffle leaves anything for it to find.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import zlib

from bumpyline import MODEL_VERSION, Scenario, codec, simulate

RUNS = [dict(phi=p, sin_theta=s, integrator=i, line_balls=n)
        for p, s in ((1.5, 0.12), (2.25, 0.08), (2.5, 0.07), (3.0, 0.06), (2.0, 0.02))
        for i, n in (("hybrid", 300), ("gear", 40))]
RUNS += [dict(phi=2.25, sin_theta=0.08, integrator="hybrid", line_balls=2000),
         dict(phi=2.25, sin_theta=0.08, integrator="hybrid", line_balls=20000),
         dict(geometry="plane", lattice="triangular", phi=2.25, sin_theta=0.08,
              integrator="hybrid", line_balls=300),
         dict(geometry="plane", coverage=0.5, phi=4.0, sin_theta=0.1, integrator="hybrid",
              line_balls=300, seed=1)]


def bodies() -> list[bytes]:
    out = []
    for f in RUNS:
        rec = simulate(Scenario(**f), progress=False).record
        windows, _ = codec._store_windows(rec.windows)
        w = codec._Writer()
        codec._tables(codec._geometry(rec), windows, rec.impacts, rec.tables, w)
        out.append(b"".join(w.chunks))
    return out


def compressors() -> dict:
    c = {"zlib 6": (lambda b: zlib.compress(b, 6), zlib.decompress),
         "zlib 1": (lambda b: zlib.compress(b, 1), zlib.decompress)}
    try:
        import zstandard as zstd

        for level in (1, 3, 9, 19):
            cc = zstd.ZstdCompressor(level=level)
            dd = zstd.ZstdDecompressor()
            c[f"zstd {level}"] = (cc.compress, dd.decompress)
    except ImportError:
        pass
    try:
        import blosc2

        for name, codec_id in (("zstd", blosc2.Codec.ZSTD), ("lz4", blosc2.Codec.LZ4)):
            for level in (1, 5, 9):
                c[f"blosc2 {name} {level}, no shuffle"] = (
                    lambda b, cid=codec_id, lv=level: blosc2.compress(
                        b, typesize=1, clevel=lv, codec=cid, filter=blosc2.Filter.NOFILTER),
                    blosc2.decompress)
        for typesize in (2, 8):  # its own byte shuffle on top (the body padded to typesize)
            c[f"blosc2 zstd 1, shuffle {typesize}"] = (
                lambda b, ts=typesize: blosc2.compress(
                    b + bytes(-len(b) % ts), typesize=ts, clevel=1, codec=blosc2.Codec.ZSTD,
                    filter=blosc2.Filter.SHUFFLE),
                lambda p, ts=typesize: blosc2.decompress(p))
    except ImportError:
        pass
    return c


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    bs = bodies()
    raw = sum(len(b) for b in bs)
    print(f"# python benchmarks/bench_codec.py --repeat {a.repeat}  (model version "
          f"{MODEL_VERSION}; load average {os.getloadavg()[0]:.2f})")
    print(f"{len(bs)} records ({', '.join(str(len(b)) for b in bs)} bytes of residuals; "
          f"{raw} in all); medians of {a.repeat}, CPU time for all records")
    print(f"{'compressor':32s} {'bytes':>8s} {'ratio':>6s} {'encode ms':>10s} "
          f"{'decode ms':>10s}")
    for name, (comp, decomp) in compressors().items():
        enc, dec = [], []
        for _ in range(a.repeat):
            t0 = time.process_time()
            packed = [comp(b) for b in bs]
            t1 = time.process_time()
            back = [decomp(p) for p in packed]
            t2 = time.process_time()
            enc.append(t1 - t0)
            dec.append(t2 - t1)
        assert all(x[:len(b)] == b for x, b in zip(back, bs)), name
        n = sum(len(p) for p in packed)
        print(f"{name:32s} {n:8d} {raw / n:6.2f} {1e3 * statistics.median(enc):10.2f} "
              f"{1e3 * statistics.median(dec):10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
