#!/usr/bin/env python3
"""A slow link between two zenoh peers: a TCP relay that delays and loses.

This kernel has no netem, so the two-namespace test puts this relay between the bridges:

    relay.py LISTEN_HOST:PORT TARGET_HOST:PORT --delay-ms 1 --loss 0.05 [--seed N]

Every chunk read from one side is written to the other `--delay-ms` after it arrived. TCP
delivers in order and resends what is lost, so a lost segment shows as a stall: with
probability `--loss` a chunk is lost once and resent after a retransmission timeout
(`--rto-ms`, default 10 ms, the order of Linux's fast retransmit at 1 kHz traffic), and the
chunks behind it in that direction wait for it. Prints one line per connection and, at the
end (SIGTERM), how many chunks it relayed and lost.
"""

import argparse
import random
import signal
import socket
import sys
import threading
import time
from collections import deque

stats = {"chunks": 0, "lost": 0, "connections": 0}
lock = threading.Lock()


def address(text):
    host, _, port = text.rpartition(":")
    return host, int(port)


def pump(src, dst, delay, loss, rto, rng):
    queue = deque()
    cond = threading.Condition()
    done = []

    def writer():
        while True:
            with cond:
                while not queue and not done:
                    cond.wait()
                if not queue:
                    break
                due, data = queue[0]
                now = time.monotonic()
                if due > now:
                    cond.wait(due - now)
                    continue
                queue.popleft()
            try:
                dst.sendall(data)
            except OSError:
                break
        try:
            dst.shutdown(socket.SHUT_WR)
        except OSError:
            pass

    t = threading.Thread(target=writer, daemon=True)
    t.start()
    last_due = 0.0
    while True:
        try:
            data = src.recv(65536)
        except OSError:
            data = b""
        if not data:
            break
        due = time.monotonic() + delay
        with lock:
            stats["chunks"] += 1
            if rng.random() < loss:
                stats["lost"] += 1
                due += rto
        due = max(due, last_due)  # in order, as TCP delivers
        last_due = due
        with cond:
            queue.append((due, data))
            cond.notify()
    with cond:
        done.append(True)
        cond.notify()
    t.join()


def serve(conn, target, args, rng):
    try:
        upstream = socket.create_connection(target)
    except OSError as e:
        print(f"relay.py: cannot reach {target[0]}:{target[1]}: {e}", flush=True)
        conn.close()
        return
    for s in (conn, upstream):
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    delay, rto = args.delay_ms / 1000, args.rto_ms / 1000
    a = threading.Thread(target=pump, args=(conn, upstream, delay, args.loss, rto, rng), daemon=True)
    b = threading.Thread(target=pump, args=(upstream, conn, delay, args.loss, rto, rng), daemon=True)
    a.start()
    b.start()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("listen", type=address)
    p.add_argument("target", type=address)
    p.add_argument("--delay-ms", type=float, default=1.0)
    p.add_argument("--loss", type=float, default=0.05)
    p.add_argument("--rto-ms", type=float, default=10.0)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    rng = random.Random(args.seed)
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(args.listen)
    server.listen()

    def finish(*_):
        print(f"relay.py: {stats['connections']} connections, {stats['chunks']} chunks, "
              f"{stats['lost']} lost and resent after {args.rto_ms:g} ms, "
              f"delay {args.delay_ms:g} ms", flush=True)
        sys.exit(0)

    signal.signal(signal.SIGTERM, finish)
    print(f"relay.py: {args.listen[0]}:{args.listen[1]} -> {args.target[0]}:{args.target[1]}, "
          f"delay {args.delay_ms:g} ms, loss {args.loss:g}", flush=True)
    while True:
        conn, _ = server.accept()
        with lock:
            stats["connections"] += 1
        serve(conn, args.target, args, rng)


if __name__ == "__main__":
    main()
