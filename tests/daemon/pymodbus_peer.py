#!/usr/bin/env python3
"""A Modbus TCP peer nobody on this project wrote: Debian's pymodbus, serving the
daemon's default register map (holding registers 0-5: rpm, torque_Nm, power_W as
float32, ABCD word order) with constant values.

usage: pymodbus_peer.py PORT MODE   MODE: normal | slow (each read answered 50 ms
late) | timeout (answered 500 ms late, past the daemon's timeout) | exception
(every read answered with ILLEGAL DATA ADDRESS)"""
import struct
import sys
import time

from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
from pymodbus.server import StartTcpServer

RPM, TORQUE_NM, POWER_W = 400.0, 4.0, 167.5


def registers(*values):
    words = []
    for v in values:
        hi, lo = struct.unpack(">HH", struct.pack(">f", v))
        words += [hi, lo]
    return words


class Block(ModbusSequentialDataBlock):
    def __init__(self, mode):
        super().__init__(0, registers(RPM, TORQUE_NM, POWER_W) + [0] * 10)
        self.mode = mode

    def validate(self, address, count=1):
        if self.mode == "exception":
            return False  # the server answers with an exception response
        return super().validate(address, count)

    def getValues(self, address, count=1):
        if self.mode == "slow":
            time.sleep(0.05)
        elif self.mode == "timeout":
            time.sleep(0.5)
        return super().getValues(address, count)


def main():
    port, mode = int(sys.argv[1]), sys.argv[2]
    block = Block(mode)
    slave = ModbusSlaveContext(hr=block, ir=block, zero_mode=True)
    StartTcpServer(context=ModbusServerContext(slaves=slave, single=True), address=("127.0.0.1", port))


if __name__ == "__main__":
    main()
