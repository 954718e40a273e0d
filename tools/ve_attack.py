#!/usr/bin/env python3
"""A local process against a running hrtc's VE channel (issue 19): prints figures, not a test.

  tools/ve_attack.py --port PORT --pid HRTC_PID [--seconds 15] [--key-file FILE]

1. five bare connects (no handshake), then 5 connects that say hello and send commands
   instead of the proof; reports whether each was closed and how fast;
2. a client that does the hello with a wrong key and sends set_gains / stop_mentoring;
3. a client that sends commands as fast as it can and never reads, for --seconds:
   the hrtc's RSS (from /proc/PID/status) before, during (max) and after, and whether
   the connection was closed. With --key-file (the hrtc's VE secret) the flooder first
   authenticates, as a real but broken VE station would; without it, it cannot get in.
The hrtc's stats JSON ("ve": handshakes_failed, auth_failed, slow_clients_closed,
commands_received) says what it saw: no command from these clients may reach it.
"""
import argparse
import hashlib
import hmac
import os
import socket
import struct
import sys
import time


def varint(v):
    out = b""
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out += bytes([b | 0x80])
        else:
            return out + bytes([b])


def field_varint(n, v):
    return varint(n << 3) + varint(v)


def field_bytes(n, b):
    return varint((n << 3) | 2) + varint(len(b)) + b


def frame(ftype, payload):
    return b"TM" + bytes([ftype, 0]) + struct.pack(">I", len(payload)) + payload


HELLO, HELLO_ACK, STATUS, COMMAND, REPLY, CHALLENGE, AUTH = 1, 2, 3, 4, 5, 6, 7


def hello(role=1):
    return frame(HELLO, field_varint(1, 2) + field_bytes(2, b"attacker") + field_varint(3, role) +
                 field_bytes(4, os.urandom(32)))


def set_gains(cid, kp=1.0, kd=0.0):
    g = varint((1 << 3) | 1) + struct.pack("<d", kp) + varint((2 << 3) | 1) + struct.pack("<d", kd)
    return frame(COMMAND, field_varint(1, cid) + field_bytes(5, g))


def stop(cid):
    return frame(COMMAND, field_varint(1, cid) + field_bytes(3, b""))


def parse_fields(buf):
    """{field number: value} of a flat protobuf message (varints and bytes only)."""
    out, i = {}, 0
    while i < len(buf):
        key, i = read_varint(buf, i)
        n, wt = key >> 3, key & 7
        if wt == 0:
            out[n], i = read_varint(buf, i)
        elif wt == 2:
            ln, i = read_varint(buf, i)
            out[n], i = buf[i:i + ln], i + ln
        else:
            raise ValueError("unexpected wire type %d" % wt)
    return out


def read_varint(buf, i):
    v, shift = 0, 0
    while True:
        b = buf[i]
        i += 1
        v |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return v, i


def load_key(path):
    for line in open(path):
        line = line.strip()
        if line and not line.startswith("#"):
            return bytes.fromhex(line)
    raise ValueError("no key line in " + path)


def proof(key, role, client_nonce, server_nonce):
    # security/challenge.cpp: crypto_kdf (BLAKE2b, context "tmveauth", subkey 1), then
    # HMAC-SHA-512-256 over label | side | role | nonces.
    sub = hashlib.blake2b(b"", digest_size=32, key=key, salt=struct.pack("<Q", 1) + bytes(8),
                          person=b"tmveauth" + bytes(8)).digest()
    msg = b"telementor ve channel v2" + bytes([1, role]) + client_nonce + server_nonce
    return hmac.new(sub, msg, hashlib.sha512).digest()[:32]


def authenticate(sock, key):
    nonce = os.urandom(32)
    sock.sendall(frame(HELLO, field_varint(1, 2) + field_bytes(2, b"broken-station") + field_varint(3, 0) +
                       field_bytes(4, nonce)))
    sock.settimeout(2)
    head = b""
    while len(head) < 8:
        head += sock.recv(8 - len(head))
    payload = b""
    while len(payload) < struct.unpack(">I", head[4:8])[0]:
        payload += sock.recv(4096)
    ch = parse_fields(payload)
    sock.sendall(frame(AUTH, field_bytes(1, proof(key, ch.get(3, 0), nonce, ch[2]))))


def rss_kb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def closed_within(sock, limit_s):
    """Seconds until the peer closed (reads and discards), or None if still open."""
    sock.settimeout(0.05)
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit_s:
        try:
            if sock.recv(65536) == b"":
                return time.monotonic() - t0
        except socket.timeout:
            continue
        except OSError:
            return time.monotonic() - t0
    return None


def connect(port):
    s = socket.create_connection(("127.0.0.1", port))
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--pid", type=int, required=True)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--key-file", help="the hrtc's VE secret: the flooder authenticates first")
    a = ap.parse_args()

    for what, payload in (("bare connect", b""), ("hello, then commands instead of the proof",
                                                   hello() + set_gains(1) + stop(2))):
        times = []
        for _ in range(5):
            s = connect(a.port)
            if payload:
                try:
                    s.sendall(payload)
                except OSError:
                    pass
            times.append(closed_within(s, 5.0))
            s.close()
        shown = ", ".join("open" if t is None else f"{t * 1e3:.0f} ms" for t in times)
        print(f"{what} x5: closed after {shown}")

    s = connect(a.port)
    s.sendall(hello())
    s.settimeout(2)
    s.recv(4096)  # the challenge
    s.sendall(frame(AUTH, field_bytes(1, os.urandom(32))) + set_gains(3) + stop(4))
    t = closed_within(s, 5.0)
    print(f"wrong-key proof + set_gains + stop: closed after {'open' if t is None else f'{t * 1e3:.0f} ms'}")
    s.close()

    before = rss_kb(a.pid)
    s = connect(a.port)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    if a.key_file:
        authenticate(s, load_key(a.key_file))
    else:
        s.sendall(hello())
    s.setblocking(False)
    burst = b"".join(stop(i) for i in range(10, 1010))
    sent = 0
    peak = before
    t0 = time.monotonic()
    closed_at = None
    while time.monotonic() - t0 < a.seconds:
        try:
            sent += s.send(burst)
        except BlockingIOError:
            time.sleep(0.001)
        except OSError:
            closed_at = time.monotonic() - t0
            break
        peak = max(peak, rss_kb(a.pid))
    s.close()
    time.sleep(0.5)
    after = rss_kb(a.pid)
    print(f"non-reading flooder ({'authenticated' if a.key_file else 'no key'}): {sent} bytes of commands sent, "
          f"{'closed by the hrtc after %.2f s' % closed_at if closed_at is not None else 'never closed'}; "
          f"hrtc RSS before {before} kB, during (max) {peak} kB, after {after} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
