#!/usr/bin/env python3
"""`sokudo serve` under load, checked against an export of the same archive.

    serve_load.py SOKUDO ARCHIVE EXPORT [--seconds 30] [--clients 8]

Starts `sokudo serve ARCHIVE --port 0`, then for --seconds has --clients threads (Python's
http.client, keep-alive connections) fetch random keys of EXPORT (a `sokudo export` of ARCHIVE
with default options: zarr.json documents and shards) -- whole, as byte ranges `a-b`, `a-` and
suffix ranges `-n` (how Zarr readers get a shard index), and HEAD -- and compares every response
with the exported file's bytes. Also: paths that try to leave the store ('..', encoded slashes,
absolute paths) must get 404 and no file content, other methods 405, an unsatisfiable range
416; the server's anonymous memory (RssAnon) is sampled during the run and must stay flat
(within 64 MiB of its value after the first second); SIGTERM must stop it cleanly (exit 0).
Prints one summary line; exits 1 on the first failure.
"""
import argparse
import http.client
import os
import random
import re
import signal
import subprocess
import sys
import threading
import time


def fail(msg):
    print("serve_load: FAIL: " + msg)
    sys.exit(1)


def rss_anon(pid):
    for line in open("/proc/%d/status" % pid):
        if line.startswith("RssAnon:"):
            return int(line.split()[1]) * 1024
    return 0


def store_files(export):
    out = {}
    for d, _, fs in os.walk(export):
        for f in fs:
            p = os.path.join(d, f)
            out[os.path.relpath(p, export)] = open(p, "rb").read()
    return out


def client(port, files, deadline, stats, errors, seed):
    rng = random.Random(seed)
    keys = sorted(files)
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    while time.time() < deadline and not errors:
        key = rng.choice(keys)
        want = files[key]
        kind = rng.randrange(5)
        headers, method = {}, "GET"
        if kind == 1 and len(want) > 1:
            a = rng.randrange(len(want))
            b = rng.randrange(a, len(want))
            headers["Range"], want = "bytes=%d-%d" % (a, b), want[a:b + 1]
        elif kind == 2:
            a = rng.randrange(len(want))
            headers["Range"], want = "bytes=%d-" % a, want[a:]
        elif kind == 3:
            n = rng.randrange(1, len(want) + 1)
            headers["Range"], want = "bytes=-%d" % n, want[-n:]
        elif kind == 4:
            method = "HEAD"
        try:
            conn.request(method, "/" + key, headers=headers)
            r = conn.getresponse()
            body = r.read()
        except (http.client.HTTPException, OSError) as e:
            errors.append("%s %s: %r" % (method, key, e))
            return
        expect_status = 206 if "Range" in headers else 200
        if r.status != expect_status:
            errors.append("%s %s %s: status %d" % (method, key, headers, r.status))
        elif method == "HEAD":
            if int(r.getheader("Content-Length")) != len(want) or body:
                errors.append("HEAD %s: Content-Length %s for %d bytes" % (key, r.getheader("Content-Length"), len(want)))
        elif body != want:
            errors.append("%s %s %s: %d bytes differ from the export" % (method, key, headers, len(body)))
        stats[0] += 1
        stats[1] += len(body)


def raw_status(port, method, path, headers=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.putrequest(method, path, skip_host=False, skip_accept_encoding=True)
    for k, v in (headers or {}).items():
        c.putheader(k, v)
    c.endheaders()
    r = c.getresponse()
    return r.status, r.read()


def hostile(port):
    for path in ["/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/0/..%2f..%2f..%2fetc%2fpasswd", "//etc/passwd",
                 "/etc/passwd", "/0/c/../../zarr.json", "/0/c/0/0/0%00", "/%2fetc%2fpasswd", "/0/zarr.json/..",
                 "/proc/self/environ", "/0/c/00/0/0", "/0/c/-1/0/0", "/99/zarr.json", "/0/c/0/0/0/0"]:
        status, body = raw_status(port, "GET", path)
        if status != 404 or b"root:" in body:
            fail("GET %s: status %d (expected 404), %d bytes" % (path, status, len(body)))
    for method in ["POST", "PUT", "DELETE"]:
        if raw_status(port, method, "/zarr.json")[0] != 405:
            fail(method + " was not refused with 405")
    if raw_status(port, "GET", "/zarr.json", {"Range": "bytes=999999999-"})[0] != 416:
        fail("an unsatisfiable range was not answered with 416")
    whole = raw_status(port, "GET", "/zarr.json")[1]
    for rng, status, body in [("bytes=5-3", 200, whole), ("bytes=0-1,4-5", 200, whole), ("items=0-3", 200, whole),
                              ("bytes=1-18446744073709551615", 206, whole[1:]), ("bytes=-99999999", 206, whole)]:
        got = raw_status(port, "GET", "/zarr.json", {"Range": rng})
        if got != (status, body):
            fail("Range %s: status %d, %d bytes (expected %d, %d bytes)" % (rng, got[0], len(got[1]), status, len(body)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sokudo")
    ap.add_argument("archive")
    ap.add_argument("export")
    ap.add_argument("--seconds", type=float, default=30)
    ap.add_argument("--clients", type=int, default=8)
    a = ap.parse_args()
    files = store_files(a.export)
    server = subprocess.Popen([a.sokudo, "serve", a.archive, "--port", "0"], stdout=subprocess.PIPE, text=True)
    line = server.stdout.readline()
    m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
    if not m:
        server.kill()
        fail("no address printed: %r" % line)
    port = int(m.group(1))
    hostile(port)
    stats, errors, rss = [0, 0], [], []
    deadline = time.time() + a.seconds
    threads = [threading.Thread(target=client, args=(port, files, deadline, stats, errors, i)) for i in range(a.clients)]
    for t in threads:
        t.start()
    start = time.time()
    while any(t.is_alive() for t in threads):
        time.sleep(0.25)
        if time.time() - start > 1:
            rss.append(rss_anon(server.pid))
    for t in threads:
        t.join()
    if errors:
        server.kill()
        fail(errors[0])
    server.send_signal(signal.SIGTERM)
    try:
        out, _ = server.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        server.kill()
        fail("did not stop within 10 s of SIGTERM")
    if server.returncode != 0 or "stopped (SIGTERM)" not in out:
        fail("exit %d after SIGTERM: %r" % (server.returncode, out))
    growth = (max(rss) - rss[0]) if rss else 0
    if growth > 64 << 20:
        fail("server memory grew by %d MiB under load" % (growth >> 20))
    print("serve_load: OK %d requests, %.1f MiB in %.0f s from %d clients (%.0f req/s), all equal to the export; "
          "RssAnon %.1f -> %.1f MiB (max %.1f); hostile paths 404; SIGTERM stop clean" %
          (stats[0], stats[1] / 2**20, a.seconds, a.clients, stats[0] / a.seconds, (rss[0] if rss else 0) / 2**20,
           (rss[-1] if rss else 0) / 2**20, (max(rss) if rss else 0) / 2**20))


if __name__ == "__main__":
    main()
