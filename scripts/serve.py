#!/usr/bin/env python3
"""Serves www/ on 127.0.0.1 with HTTP range requests (RFC 7233, one range), so
the page reads a large same-origin recording (`?url=`) by byte range instead of
downloading it whole. Python's own http.server has no range support. Every
response carries the page's Content-Security-Policy; directories are not listed.

    python3 scripts/serve.py [--port 8080] [--directory www]
"""
import argparse
import os
import re
from functools import partial
from http.server import HTTPStatus, SimpleHTTPRequestHandler, ThreadingHTTPServer

# The policy of www/index.html's <meta> (bench.html's is stricter still; a
# page obeys both). As a header it also covers the workers, which a <meta>
# cannot: they run the wasm ('wasm-unsafe-eval') and fetch same-origin bytes.
CSP = ("default-src 'none'; script-src 'self' 'wasm-unsafe-eval'; worker-src 'self'; style-src 'self'; "
       "img-src 'self' blob: data:; connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'none'")
# One range; at most 19 digits a bound (a longer number is no byte of a file,
# and Python refuses to parse one of over 4300 digits).
RANGE = re.compile(r"bytes=(\d{0,19})-(\d{0,19})")


def byte_range(header, size):
    """The bytes (first, last) a Range header asks of a `size`-byte file;
    None to send the whole file (no range, or one this server does not take:
    several, malformed); "unsatisfiable" when no byte of it is in the file."""
    match = RANGE.fullmatch(header.strip())
    if not match or match.groups() == ("", ""):
        return None
    first, last = match.groups()
    if first == "":  # suffix range: the last N bytes
        start, end = max(size - int(last), 0), size - 1
    else:
        start, end = int(first), min(int(last) if last else size - 1, size - 1)
    if start > end or start >= size:
        return "unsatisfiable"
    return start, end


class RangeHandler(SimpleHTTPRequestHandler):
    extensions_map = {**SimpleHTTPRequestHandler.extensions_map, ".wasm": "application/wasm", ".mjs": "text/javascript"}

    def log_message(self, *args):  # quiet: the tests start this per run
        pass

    def end_headers(self):
        self.send_header("Accept-Ranges", "bytes")
        self.send_header("Cache-Control", "no-cache")
        self.send_header("Content-Security-Policy", CSP)
        super().end_headers()

    def list_directory(self, path):
        self.send_error(HTTPStatus.NOT_FOUND, "No directory listings")
        return None

    def send_head(self):
        self.range_left = None  # a keep-alive connection's previous request may have set it
        path = self.translate_path(self.path)
        if not os.path.isfile(path):
            return super().send_head()
        try:
            size = os.path.getsize(path)
            wanted = byte_range(self.headers.get("Range", ""), size)
            f = open(path, "rb") if isinstance(wanted, tuple) else None
        except (OSError, ValueError):  # gone or unreadable meanwhile: the ordinary path answers
            return super().send_head()
        if wanted is None:
            return super().send_head()
        if wanted == "unsatisfiable":
            self.send_response(416)
            self.send_header("Content-Range", f"bytes */{size}")
            self.send_header("Content-Length", "0")
            self.end_headers()
            return None
        start, end = wanted
        f.seek(start)
        self.send_response(206)
        self.send_header("Content-Type", self.guess_type(path))
        self.send_header("Content-Range", f"bytes {start}-{end}/{size}")
        self.send_header("Content-Length", str(end - start + 1))
        self.end_headers()
        self.range_left = end - start + 1
        return f

    def copyfile(self, source, outputfile):
        left = getattr(self, "range_left", None)
        if left is None:
            return super().copyfile(source, outputfile)
        while left > 0:
            block = source.read(min(left, 1 << 20))
            if not block:
                break
            outputfile.write(block)
            left -= len(block)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=8080)
    ap.add_argument("--bind", default="127.0.0.1")
    ap.add_argument("--directory", default=os.path.join(os.path.dirname(__file__), "..", "www"))
    args = ap.parse_args()
    server = ThreadingHTTPServer((args.bind, args.port), partial(RangeHandler, directory=args.directory))
    print(f"serving {os.path.abspath(args.directory)} at http://{args.bind}:{args.port}/", flush=True)
    server.serve_forever()


if __name__ == "__main__":
    main()
