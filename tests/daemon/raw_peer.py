#!/usr/bin/env python3
"""A hostile Modbus TCP peer on a raw socket: it answers read requests (functions 3 and
4) with the daemon's default map (float32 ABCD: rpm 400, torque_Nm 4, power_W 167.5),
except that every EVERY-th answer is spoiled the MODE's way. It counts what it sent and
writes "good G bad B" to STATS each time a connection closes.

usage: raw_peer.py PORT MODE EVERY STATS
MODE, the spoiled answer (its rpm register reads -777 where the frame carries values):
  unit          wrong unit id
  protocol      protocol id 1
  length_short  MBAP length 2 short of the frame (2 stray bytes follow)
  length_long   MBAP length 2 longer than the frame (the rest never comes)
  tid           transaction id of another request
  bytecount     byte count one register short
  function      function code 2 in the answer
  nan | inf     a well-formed answer with rpm NaN or +inf
  value         a well-formed answer with rpm -777 (valid ranges catch it)
  silent        accepts connections and never answers (EVERY ignored)
  dribble       every answer sent one byte per 150 ms (EVERY ignored)
  none          every answer good
  stopped       every answer good, of a stopped mill: rpm 0, torque 0.5, power 20 W
"""
import socket
import socketserver
import struct
import sys
import threading
import time

PORT, MODE, EVERY, STATS = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4]
lock = threading.Lock()
good = bad = 0


def regs(rpm, torque=4.0, power=167.5):
    return struct.pack(">fff", rpm, torque, power)


def answer(tid, unit, fc, addr, count, spoil):
    data = regs(0.0, 0.5, 20.0) if MODE == "stopped" else regs(400.0)
    if spoil:
        data = regs({"nan": float("nan"), "inf": float("inf")}.get(MODE, -777.0))
    data = (data + b"\0" * 250)[addr * 2:addr * 2 + 2 * count]
    proto, runit, rfc, bc = 0, unit, fc, len(data)
    extra = b""
    length = 3 + len(data)
    if spoil:
        if MODE == "unit":
            runit = (unit + 1) % 256
        elif MODE == "protocol":
            proto = 1
        elif MODE == "length_short":
            length -= 2
        elif MODE == "length_long":
            length += 2
        elif MODE == "tid":
            tid = (tid + 1000) % 65536
        elif MODE == "bytecount":
            data = data[:-2]
            bc = len(data)
            length = 3 + len(data)
        elif MODE == "function":
            rfc = 2
    return struct.pack(">HHHBBB", tid, proto, length, runit, rfc, bc) + data + extra


def save():
    with lock:
        with open(STATS, "w") as f:
            f.write("good %d bad %d\n" % (good, bad))


class Handler(socketserver.BaseRequestHandler):
    def handle(self):
        global good, bad
        s = self.request
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        buf = b""
        n = 0
        try:
            while True:
                chunk = s.recv(4096)
                if not chunk:
                    break
                if MODE == "silent":
                    continue
                buf += chunk
                while len(buf) >= 12:
                    tid, _, _, unit, fc, addr, count = struct.unpack(">HHHBBHH", buf[:12])
                    buf = buf[12:]
                    n += 1
                    spoil = MODE not in ("none", "dribble", "stopped") and EVERY > 0 and n % EVERY == 0
                    frame = answer(tid, unit, fc, addr, count, spoil)
                    with lock:
                        if spoil:
                            bad += 1
                        else:
                            good += 1
                    if MODE == "dribble":
                        for i in range(len(frame)):
                            s.sendall(frame[i:i + 1])
                            time.sleep(0.15)
                    else:
                        s.sendall(frame)
        except OSError:
            pass
        save()


class Server(socketserver.ThreadingTCPServer):
    allow_reuse_address = True
    daemon_threads = True


if __name__ == "__main__":
    save()
    with Server(("127.0.0.1", PORT), Handler) as srv:
        srv.serve_forever()
