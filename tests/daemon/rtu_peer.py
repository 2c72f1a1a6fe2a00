#!/usr/bin/env python3
"""A hostile Modbus RTU slave on a serial line (one end of a socat pty pair): it answers
read requests (functions 3 and 4) for its unit with the daemon's default map (float32
ABCD: rpm 400, torque_Nm 4, power_W 167.5), and every EVERY-th answer the MODE's way.
It counts the good answers (those the master should store) and the bad ones, and
rewrites "good G bad B" in STATS after each answer.

usage: rtu_peer.py DEVICE UNIT MODE EVERY STATS
MODE:
  junk   every EVERY-th answer is good but followed by 5 junk bytes (line noise, an
         RS-485 echo): the answer counts as good, the junk must not spoil the next one
  crc    every EVERY-th answer has a wrong CRC (bad)
  slave  every EVERY-th answer comes from another unit id (bad)
  function every EVERY-th answer carries function 2 (bad)
  none   every answer good
"""
import struct
import sys
import time

import serial

DEVICE, UNIT, MODE, EVERY, STATS = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), sys.argv[5]


def crc16(data):
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return struct.pack("<H", crc)


REGS = struct.pack(">fff", 400.0, 4.0, 167.5) + b"\0" * 250
port = serial.Serial(DEVICE, 115200, timeout=0.05)
good = bad = served = 0
buf = b""


def write_stats():
    with open(STATS + ".tmp", "w") as f:
        f.write("good %d bad %d\n" % (good, bad))
    import os
    os.replace(STATS + ".tmp", STATS)


write_stats()
while True:
    buf += port.read(max(1, port.in_waiting))  # returns on the first byte (or the 50 ms timeout)
    # A read request is 8 bytes: unit, function, address, count, CRC.
    while len(buf) >= 8:
        frame = buf[:8]
        if frame[0] != UNIT or frame[1] not in (3, 4) or crc16(frame[:6]) != frame[6:8]:
            buf = buf[1:]  # not a request of ours: resynchronise byte by byte
            continue
        buf = buf[8:]
        addr, count = struct.unpack(">HH", frame[2:6])
        data = REGS[addr * 2:addr * 2 + 2 * count]
        served += 1
        spoil = MODE != "none" and served % EVERY == 0
        unit, fc = UNIT, frame[1]
        if spoil and MODE == "slave":
            unit = (UNIT % 247) + 1
        if spoil and MODE == "function":
            fc = 2
        body = bytes([unit, fc, len(data)]) + data
        crc = crc16(body)
        if spoil and MODE == "crc":
            crc = bytes([crc[0] ^ 0x5A, crc[1]])
        out = body + crc
        if spoil and MODE == "junk":
            out += b"\x00\xff\x13\x37\x42"
        port.write(out)
        port.flush()
        if spoil and MODE != "junk":
            bad += 1
        else:
            good += 1
        write_stats()
