#!/usr/bin/env python3
"""The native peer of rovmap's ROS 1 bag rows (bench/run.mjs): `rosbags`
(pure Python; rosbags.rosbag1.Reader) reading whole bags, and the lz4
re-compression of a bag the harness also times. Prints one JSON object.

    python3 bench/bag_peer.py read BAG [BAG ...] [--runs N]
    python3 bench/bag_peer.py lz4 IN.bag OUT.bag

read: one full read = what `rovmap-bench bag-read` times: open the bag
(rosbags reads the bag header, connections, chunk infos and every chunk's
index data records) and iterate `reader.messages()` over every connection,
in log-time order, touching each message's raw bytes (`len(raw)`); nothing
is deserialised on either side. One warm-up (the file in the page cache),
then the median of N runs, each from a closed file.

lz4: the same connections and messages rewritten by rosbags.rosbag1.Writer
with LZ4 chunks (roslz4's frame format; rosbags' default 1 MiB chunks).
"""
import argparse
import importlib.metadata
import json
import os
import time

from rosbags.rosbag1 import Reader, Writer


def full_read(path):
    started = time.perf_counter()
    with Reader(path) as reader:
        opened = time.perf_counter()
        messages = payload = 0
        for _connection, _timestamp, raw in reader.messages():
            messages += 1
            payload += len(raw)
        compressions = sorted({compression_of(c.decompressor) for c in reader.chunks.values()})
    done = time.perf_counter()
    return messages, payload, (opened - started) * 1e3, (done - started) * 1e3, compressions


def compression_of(decompressor):
    """rosbags keeps a chunk's decompressor, not its name: bz2.decompress, lz4.frame.decompress, or identity."""
    module = getattr(decompressor, "__module__", "") or ""
    return "bz2" if module == "bz2" else "lz4" if module.startswith("lz4") else "none"


def median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2]


def read(paths, runs):
    out = []
    for path in paths:
        messages, payload, _, _, compressions = full_read(path)  # warm-up
        open_ms, total_ms = [], []
        for _ in range(runs):
            m, p, opened, total, _ = full_read(path)
            if (m, p) != (messages, payload):
                raise SystemExit(f"{path}: two reads disagree ({m}, {p}) != ({messages}, {payload})")
            open_ms.append(opened)
            total_ms.append(total)
        out.append({"bag": path, "bytes": os.path.getsize(path), "messages": messages, "payload_bytes": payload,
                    "compression": compressions, "runs": runs,
                    "full_read": {"samples": runs, "median_ms": median(total_ms), "min_ms": min(total_ms)},
                    "open": {"samples": runs, "median_ms": median(open_ms)}})
    return {"rosbags": importlib.metadata.version("rosbags"), "bags": out}


def lz4(src, dst):
    if os.path.exists(dst):
        os.remove(dst)
    with Reader(src) as reader:
        writer = Writer(dst)
        writer.set_compression(Writer.CompressionFormat.LZ4)
        with writer:
            out = {}
            for c in reader.connections:
                out[c.id] = writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest,
                                                  callerid=c.ext.callerid, latching=c.ext.latching)
            messages = 0
            for connection, timestamp, raw in reader.messages():
                writer.write(out[connection.id], timestamp, raw)
                messages += 1
    return {"rosbags": importlib.metadata.version("rosbags"), "bag": dst, "bytes": os.path.getsize(dst),
            "messages": messages}


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("read")
    r.add_argument("bags", nargs="+")
    r.add_argument("--runs", type=int, default=5)
    w = sub.add_parser("lz4")
    w.add_argument("src")
    w.add_argument("dst")
    a = ap.parse_args()
    print(json.dumps(read(a.bags, max(a.runs, 1)) if a.command == "read" else lz4(a.src, a.dst)))


if __name__ == "__main__":
    main()
