#!/usr/bin/env python3
"""Drive `pipesnake virtual-bus` with the official ROBOTIS DynamixelSDK, unchanged.

    pip install dynamixel-sdk
    pipesnake virtual-bus --link /tmp/pipesnake-bus &
    python3 scripts/sdk_check.py /tmp/pipesnake-bus

Pings every servo, reads the model number and present position, writes the operating mode,
goal position and torque enable, sync-reads present position, sync-writes goal positions,
and checks the answers. Prints `N passed, M failed` and exits non-zero on any failure.
"""
import sys
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

PORT = sys.argv[1] if len(sys.argv) > 1 else "/tmp/pipesnake-bus"
IDS = list(range(1, 25))
ADDR_OPERATING_MODE, ADDR_TORQUE_ENABLE, ADDR_GOAL_POSITION = 11, 64, 116
ADDR_PRESENT_POSITION, ADDR_MODEL = 132, 0

passed, failed = 0, 0


def check(what, ok, detail=""):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print(f"FAIL: {what} {detail}")


port = PortHandler(PORT)
if not port.openPort() or not port.setBaudRate(1000000):
    print(f"cannot open {PORT}")
    sys.exit(2)
ph = PacketHandler(2.0)

for dxl_id in IDS:
    model, res, err = ph.ping(port, dxl_id)
    check(f"ping {dxl_id}", res == COMM_SUCCESS and err == 0 and model == 1000, f"model {model} res {res} err {err}")

value, res, err = ph.read2ByteTxRx(port, 3, ADDR_MODEL)
check("read model number", res == COMM_SUCCESS and value == 1000, f"{value} {res}")
pos, res, err = ph.read4ByteTxRx(port, 5, ADDR_PRESENT_POSITION)
check("read present position", res == COMM_SUCCESS and 0 < pos < 4096, f"{pos} {res}")

res, err = ph.write1ByteTxRx(port, 5, ADDR_OPERATING_MODE, 5)
check("write operating mode 5", res == COMM_SUCCESS and err == 0, f"{res} {err}")
res, err = ph.write4ByteTxRx(port, 5, ADDR_GOAL_POSITION, 2100)
check("write goal position", res == COMM_SUCCESS and err == 0, f"{res} {err}")
value, res, err = ph.read4ByteTxRx(port, 5, ADDR_GOAL_POSITION)
check("read back goal position", res == COMM_SUCCESS and value == 2100, f"{value}")
res, err = ph.write1ByteTxRx(port, 5, ADDR_TORQUE_ENABLE, 1)
check("torque on", res == COMM_SUCCESS and err == 0, f"{res} {err}")
# EEPROM is locked while torque is on: an access error, as on a real servo.
res, err = ph.write1ByteTxRx(port, 5, ADDR_OPERATING_MODE, 3)
check("EEPROM locked with torque on", res == COMM_SUCCESS and err == 7, f"{res} {err}")

sync_read = GroupSyncRead(port, ph, ADDR_PRESENT_POSITION, 4)
for dxl_id in IDS:
    sync_read.addParam(dxl_id)
res = sync_read.txRxPacket()
check("sync read", res == COMM_SUCCESS, f"{res}")
for dxl_id in IDS:
    ok = sync_read.isAvailable(dxl_id, ADDR_PRESENT_POSITION, 4)
    check(f"sync read {dxl_id}", ok and 0 < sync_read.getData(dxl_id, ADDR_PRESENT_POSITION, 4) < 4096)

sync_write = GroupSyncWrite(port, ph, ADDR_GOAL_POSITION, 4)
for dxl_id in (1, 2):
    sync_write.addParam(dxl_id, list((2000 + dxl_id).to_bytes(4, "little")))
check("sync write", sync_write.txPacket() == COMM_SUCCESS)
time.sleep(0.05)
for dxl_id in (1, 2):
    value, res, err = ph.read4ByteTxRx(port, dxl_id, ADDR_GOAL_POSITION)
    check(f"sync write reached {dxl_id}", value == 2000 + dxl_id, f"{value}")

res, err = ph.write1ByteTxRx(port, 5, ADDR_TORQUE_ENABLE, 0)
check("torque off", res == COMM_SUCCESS and err == 0)
port.closePort()
print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
