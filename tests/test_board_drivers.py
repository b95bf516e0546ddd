"""The Teensy 4.1 board's sensor drivers, on the host (issue 12 item 5).

The hardware-free parts of board/sensors.c, built with the host cc and driven through ctypes:

* board/quad.c, the quadrature state-table decoder of the encoder interrupts: every (old, new) pair of the
  two lines against the Gray-code sequence, 12 counts per motor revolution (MotorParams.encoder_cpr), the
  modulo-2^32 wrap, illegal steps counted and not applied; and the figure the GPIO decoder must follow:
  the motor's top count rate from hand_urdf.params.
* board/calrec.c, the calibration record: CRC-32 equal to zlib's, a record written by board/calrec.py read
  back to the bit, and every way a record can be missing or corrupt refused.
* board/ads1015.c, the ADS1015 round scheduler, run over a bit-timed model of the LPI2C master (its FIFO,
  status flags and commands, RM rev. 3 ch. 47) and of ADS1015s (TI SBAS473: pointer, Config and Conversion
  registers, single-shot conversions of 1 / 3300 s + the wake-up): the board's layout (five ADS1015s, two
  buses, 400 kHz) reads every channel fresh within the 1 ms tick; the channel table's two multiplexed ADCs
  (3 + 2 conversions per tick on one bus) cannot, and the third slot is the failure value, never a stale
  code; a NACK, a stuck bus and a slow bus fail only what did not complete, and the next tick recovers.
The ELF side (the .calib section's address, the encoder interrupt's vector) is in test_board_image.py.
"""

from __future__ import annotations

import ctypes
import math
import random
import struct
import subprocess
import zlib
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import pytest

from firmware_port.board import calrec
from hand_urdf.params import DEFAULT_HAND

FW = Path(__file__).resolve().parents[1] / "firmware_port"
FAIL = -1  # PSF_HAL_ADC_FAIL

SHIM = r"""
#include <stddef.h>
#include "ads1015.h"
size_t shim_bus_size(void) { return sizeof(ads_bus_t); }
int32_t shim_code(const ads_bus_t *b, uint32_t ch) { return b->code[ch]; }
uint32_t shim_n_nack(const ads_bus_t *b) { return b->n_nack; }
uint32_t shim_n_late(const ads_bus_t *b) { return b->n_late; }
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("board_drivers")
    (d / "shim.c").write_text(SHIM)
    out = d / "libboard_drivers.so"
    srcs = [FW / "board" / n for n in ("quad.c", "calrec.c", "ads1015.c")] + [d / "shim.c"]
    r = subprocess.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wconversion", "-O2",
                        "-shared", "-fPIC", f"-I{FW / 'board'}", f"-I{FW / 'include'}", *map(str, srcs), "-o",
                        str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    L = ctypes.CDLL(str(out))
    L.quad_sample.restype = ctypes.c_int32
    L.calrec_crc32.restype = ctypes.c_uint32
    L.calrec_crc32.argtypes = [ctypes.c_char_p, ctypes.c_uint32]
    L.calrec_parse.argtypes = [ctypes.c_char_p, ctypes.c_void_p]
    L.shim_bus_size.restype = ctypes.c_size_t
    L.shim_code.restype = ctypes.c_int32
    L.shim_n_nack.restype = ctypes.c_uint32
    L.shim_n_late.restype = ctypes.c_uint32
    L.ads_bus_round_done.restype = ctypes.c_bool
    return L


# ----------------------------------------------------------------------------- quadrature decoder
class Quad(ctypes.Structure):
    _fields_ = [("count", ctypes.c_int32), ("errors", ctypes.c_uint32), ("state", ctypes.c_uint8)]


GRAY = [(0, 0), (0, 1), (1, 1), (1, 0)]  # forward order of (A, B): +1 per step


def test_every_transition_of_the_state_table_follows_the_gray_code(lib):
    for i, old in enumerate(GRAY):
        for j, new in enumerate(GRAY):
            q = Quad()
            lib.quad_init(ctypes.byref(q), *old)
            step = lib.quad_sample(ctypes.byref(q), *new)
            d = (j - i) % 4
            want, err = {0: (0, 0), 1: (1, 0), 3: (-1, 0), 2: (0, 1)}[d]  # 2: both lines changed
            assert (step, q.count, q.errors) == (want, want, err), (old, new)


def edges(n_counts: int, start: int = 0) -> List[Tuple[int, int]]:
    """The (A, B) levels after each of n_counts edges from Gray position start (negative: backwards)."""
    s = 1 if n_counts >= 0 else -1
    return [GRAY[(start + s * (k + 1)) % 4] for k in range(abs(n_counts))]


def test_a_motor_revolution_is_12_counts_both_ways_and_glitches_are_counted_not_applied(lib):
    cpr = DEFAULT_HAND.motor.encoder_cpr
    q = Quad()
    lib.quad_init(ctypes.byref(q), 0, 0)
    for a, b in edges(10 * cpr):  # ten revolutions forward, then four back
        lib.quad_sample(ctypes.byref(q), a, b)
        lib.quad_sample(ctypes.byref(q), a, b)  # the other line's interrupt: no change, no count
    assert q.count == 10 * cpr and q.errors == 0
    pos = (10 * cpr) % 4
    for a, b in edges(-4 * cpr, pos):
        lib.quad_sample(ctypes.byref(q), a, b)
    assert q.count == 6 * cpr and q.errors == 0
    a, b = GRAY[(pos - 4 * cpr + 2) % 4]  # a missed edge: both lines differ from the last sample
    assert lib.quad_sample(ctypes.byref(q), a, b) == 0
    assert q.count == 6 * cpr and q.errors == 1


def test_the_count_wraps_modulo_2_32(lib):
    q = Quad(count=2**31 - 2, errors=0, state=0)
    for a, b in edges(4):
        lib.quad_sample(ctypes.byref(q), a, b)
    assert q.count == -(2**31) + 2  # INT32_MAX - 1 + 4, modulo 2^32 (no signed overflow)


def test_the_encoder_count_rate_at_the_motors_top_speed():
    """The figure board/sensors.c's GPIO decoder is sized for (its docstring: 6356 and 1382 counts/s)."""
    m, th = DEFAULT_HAND.motor, DEFAULT_HAND.thumb
    finger = m.no_load_speed / m.excursion_per_count
    cmc = th.cmc_speed * th.cmc_worm_ratio / (2 * math.pi) * m.encoder_cpr
    assert round(finger) == 6356 and round(cmc) == 1382
    assert 1e6 / finger > 157  # us between edges at full speed, >> the interrupt's < 1 us


# ----------------------------------------------------------------------------- calibration record
class CalRec(ctypes.Structure):
    _fields_ = [("slope", ctypes.c_float * 5), ("intercept", ctypes.c_float * 5), ("metres_per_count", ctypes.c_float)]


OK, MISSING, BAD_VERSION, BAD_LENGTH, BAD_CRC, BAD_VALUE = range(6)
SLOPES = [0.066, 0.0655, 0.0671, 0.0649, 0.0702]
INTERCEPTS = [-1.0, -0.93, -1.12, -0.88, -1.05]
MPC = DEFAULT_HAND.motor.excursion_per_count


def parse(lib, rec: bytes) -> Tuple[int, CalRec]:
    out = CalRec()
    return lib.calrec_parse(rec, ctypes.byref(out)), out


def test_crc32_is_zlibs(lib):
    rng = random.Random(12)
    for n in (0, 1, 52, 1000):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert lib.calrec_crc32(data, n) == zlib.crc32(data)
    assert lib.calrec_crc32(b"123456789", 9) == 0xCBF43926  # the catalogued CRC-32 check value


def test_a_record_written_by_calrec_py_reads_back_to_the_bit(lib):
    rec = calrec.encode(SLOPES, INTERCEPTS, MPC)
    assert len(rec) == calrec.BYTES == 56
    status, out = parse(lib, rec)
    assert status == OK
    f32 = lambda v: struct.unpack("<f", struct.pack("<f", v))[0]
    assert list(out.slope) == [f32(v) for v in SLOPES] and list(out.intercept) == [f32(v) for v in INTERCEPTS]
    assert out.metres_per_count == f32(MPC)
    hx = calrec.ihex(rec).split()
    assert hx[0] == ":02000004607B1F" and hx[-1] == ":00000001FF"  # upper address 0x607B, then EOF
    data = b"".join(bytes.fromhex(h[9:-2]) for h in hx[1:-1])
    assert data == rec and int(hx[1][3:7], 16) == calrec.ADDR & 0xFFFF == 0xF000


def test_missing_and_corrupt_records_are_refused(lib):
    rec = calrec.encode(SLOPES, INTERCEPTS, MPC)
    assert parse(lib, b"\xff" * 56)[0] == MISSING  # erased flash: never calibrated
    assert parse(lib, b"\x00" * 56)[0] == MISSING
    body = bytearray(rec)
    body[4] = 2
    assert parse(lib, bytes(body))[0] == BAD_VERSION
    body = bytearray(rec)
    body[6] = 60
    assert parse(lib, bytes(body))[0] == BAD_LENGTH
    for i in range(8, 56):  # any single bit flipped in the values or the CRC
        for bit in (0, 7):
            body = bytearray(rec)
            body[i] ^= 1 << bit
            assert parse(lib, bytes(body))[0] == BAD_CRC, (i, bit)


@pytest.mark.parametrize("slope0,mpc", [(0.0, MPC), (-0.066, MPC), (float("nan"), MPC), (float("inf"), MPC),
                                        (0.066, 0.0), (0.066, float("nan"))])
def test_a_record_with_a_good_crc_but_a_physically_impossible_value_is_refused(lib, slope0, mpc):
    vals = [slope0] + SLOPES[1:] + INTERCEPTS + [mpc]
    body = struct.pack("<IHH5f5ff", calrec.MAGIC, 1, 56, *vals)
    assert parse(lib, body + struct.pack("<I", zlib.crc32(body)))[0] == BAD_VALUE
    with pytest.raises(ValueError):
        calrec.encode([slope0] + SLOPES[1:], INTERCEPTS, mpc)


# ----------------------------------------------------------------------------- ADS1015 scheduler
MCR, MSR, MFSR, MTDR, MRDR = 0x10, 0x14, 0x5C, 0x60, 0x70
TDF, SDF, NDF, MBF = 1 << 0, 1 << 9, 1 << 10, 1 << 24
RXEMPTY = 1 << 14
CMD_TX, CMD_RX, CMD_STOP, CMD_START = 0, 1, 2, 4
CONV_US = 1e6 / 3300 + 20  # an ADS1015 single-shot conversion at 3300 SPS with its wake-up [us]


class Ads1015:
    """Registers of one ADS1015 (TI SBAS473 8.5, 8.6): a Config write with OS = 1 starts one single-shot
    conversion of its MUX input; the Conversion register changes only when that conversion ends."""

    def __init__(self, conv_us: float = CONV_US) -> None:
        self.conv_us = conv_us
        self.inputs = [0, 0, 0, 0]  # code of each AIN against GND at the moment it is sampled
        self.ptr = 0
        self.config = 0x8583
        self.conversion = 0
        self.pending: Optional[Tuple[float, int]] = None  # (ready time, code)
        self.wbuf: List[int] = []
        self.rbuf: List[int] = []
        self.n_conv = 0

    def update(self, t: float) -> None:
        if self.pending and t >= self.pending[0]:
            self.conversion = (self.pending[1] << 4) & 0xFFFF
            self.pending = None

    def start(self, rw: int) -> None:
        if self.wbuf:  # a repeated START after a pointer write: the pointer is set
            self.ptr = self.wbuf[0] & 3
        self.wbuf = []
        if rw:
            v = self.conversion if self.ptr == 0 else self.config
            self.rbuf = [v >> 8, v & 0xFF]

    def write(self, b: int) -> None:
        self.wbuf.append(b)

    def read(self) -> int:
        return self.rbuf.pop(0) if self.rbuf else 0xFF

    def stop(self, t: float) -> None:
        if self.wbuf:
            self.ptr = self.wbuf[0] & 3
        if len(self.wbuf) == 3 and self.ptr == 1:
            self.config = self.wbuf[1] << 8 | self.wbuf[2]
            if self.config & 0x8000:
                mux = (self.config >> 12) & 7
                assert mux >= 4, "single-ended inputs only"
                assert (self.config >> 9) & 7 == 1 and (self.config >> 5) & 7 == 6 and self.config & 0x100
                self.pending = (t + self.conv_us, self.inputs[mux - 4])
                self.n_conv += 1
        self.wbuf = []


class Lpi2cModel:
    """An LPI2C master (RM rev. 3 ch. 47) on a bus of ADS1015s, timed in bit times of the SCL rate: a word
    of the 4-deep transmit FIFO goes on the wire when the previous one is done; START + address 10 bits,
    a transmitted byte 9, received bytes 9 each, STOP 1; NACK of an absent address sets NDF."""

    def __init__(self, hz: float, devices: Dict[int, Ads1015]) -> None:
        self.bit = 1e6 / hz
        self.devices = devices
        self.now = 0.0
        self.free_at = 0.0
        self.txq: List[int] = []
        self.rx: List[int] = []
        self.msr = 0
        self.cur: Optional[Ads1015] = None
        self.nacked = False
        self.stuck = False  # a device holding SDA low: nothing completes
        self.resets = 0
        self.writes: List[Tuple[int, int]] = []

    def advance(self, t: float) -> None:
        self.now = t
        for d in self.devices.values():
            d.update(t)
        while self.txq and not self.stuck:
            w = self.txq[0]
            cmd, data = (w >> 8) & 7, w & 0xFF
            bits = {CMD_START: 10, CMD_TX: 9, CMD_RX: 9 * (data + 1), CMD_STOP: 1}[cmd]
            start = max(self.free_at, 0.0)
            if start + bits * self.bit > t:
                return
            self.txq.pop(0)
            self.free_at = end = start + bits * self.bit
            for d in self.devices.values():
                d.update(end)
            if cmd == CMD_START:
                self.cur = self.devices.get(data >> 1)
                self.nacked = self.cur is None
                if self.nacked:
                    self.msr |= NDF
                else:
                    self.cur.start(data & 1)
            elif cmd == CMD_TX and not self.nacked:
                self.cur.write(data)
            elif cmd == CMD_RX and not self.nacked:
                self.rx += [self.cur.read() for _ in range(data + 1)]
            elif cmd == CMD_STOP:
                if self.cur is not None and not self.nacked:
                    self.cur.stop(end)
                self.cur = None
                self.nacked = False
                self.msr |= SDF
        if not self.txq:
            self.free_at = max(self.free_at, t)

    def rd(self, _ctx, off: int) -> int:
        self.advance(self.now)
        if off == MSR:
            busy = bool(self.txq) or self.cur is not None
            return self.msr | (MBF if busy else 0) | (TDF if len(self.txq) < 4 else 0)
        if off == MFSR:
            return min(len(self.txq), 4) | min(len(self.rx), 4) << 16
        if off == MRDR:
            return self.rx.pop(0) if self.rx else RXEMPTY
        return 0

    def wr(self, _ctx, off: int, v: int) -> None:
        self.writes.append((off, v))
        if off == MTDR:
            assert len(self.txq) < 4, "the scheduler overfilled the 4-word transmit FIFO"
            if not self.txq:
                self.free_at = max(self.free_at, self.now)
            self.txq.append(v)
        elif off == MSR:
            self.msr &= ~(v & 0x7F00)
        elif off == MCR:
            if v & (1 << 8):
                self.txq.clear()
            if v & (1 << 9):
                self.rx.clear()
            if v & 2:  # software reset of the master: the bus released, the FIFOs empty
                self.resets += 1
                self.txq.clear()
                self.rx.clear()
                self.cur = None
                self.nacked = False
                self.stuck = False
                self.msr = 0


RD = ctypes.CFUNCTYPE(ctypes.c_uint32, ctypes.c_void_p, ctypes.c_uint32)
WR = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_uint32, ctypes.c_uint32)


class Io(ctypes.Structure):
    _fields_ = [("rd", RD), ("wr", WR), ("ctx", ctypes.c_void_p)]


class Timing(ctypes.Structure):
    _fields_ = [("mccr0", ctypes.c_uint32), ("mcfgr1", ctypes.c_uint32), ("mcfgr2", ctypes.c_uint32),
                ("mcfgr3", ctypes.c_uint32)]


class Device(ctypes.Structure):
    _fields_ = [("addr", ctypes.c_uint8), ("n_slots", ctypes.c_uint8), ("mux", ctypes.c_uint8 * 4),
                ("channel", ctypes.c_uint8 * 4)]


class Bus:
    """ads_bus_t over an Lpi2cModel, stepped on a 10 us clock (the board's poll loop is faster)."""

    def __init__(self, lib, hz: float, layout: Sequence[Tuple[int, Sequence[int], Sequence[int]]],
                 conv_us: float = CONV_US, present: Optional[Sequence[int]] = None) -> None:
        self.lib = lib
        addrs = [a for a, _m, _c in layout]
        self.ads = {a: Ads1015(conv_us) for a in addrs if present is None or a in present}
        self.model = Lpi2cModel(hz, self.ads)
        self.rd, self.wr = RD(self.model.rd), WR(self.model.wr)  # kept alive with the bus
        self.devs = (Device * len(layout))()
        for i, (a, mux, ch) in enumerate(layout):
            self.devs[i].addr, self.devs[i].n_slots = a, len(mux)
            for k, (m, c) in enumerate(zip(mux, ch)):
                self.devs[i].mux[k], self.devs[i].channel[k] = m, c
        self.layout = layout
        self.buf = ctypes.create_string_buffer(lib.shim_bus_size())
        self.t = 0
        self.round_end: Optional[int] = None
        lib.ads_bus_init(self.buf, Io(self.rd, self.wr, None), ctypes.byref(Timing()), self.devs,
                         ctypes.c_uint32(len(layout)), ctypes.c_uint32(364), ctypes.c_uint32(0))

    def set_inputs(self, value) -> None:
        for a, mux, ch in self.layout:
            if a in self.ads:
                for m, c in zip(mux, ch):
                    self.ads[a].inputs[m] = value(c)

    def run_tick(self, busy_us: int = 0) -> Tuple[Dict[int, int], Optional[int]]:
        """Steps to the next tick start; returns the codes handed out there and when the round finished
        (us after its start, None if it did not). busy_us: the tick's own work, during which the idle loop
        does not poll (the hardware still empties the FIFO it was given at the tick start)."""
        t0, self.round_end = self.t, None
        while self.t < t0 + 1000:
            self.t += 10
            self.model.advance(self.t)
            if busy_us <= self.t - t0 < 1000:
                self.lib.ads_bus_step(self.buf, ctypes.c_uint32(self.t))
                if self.round_end is None and self.lib.ads_bus_round_done(self.buf):
                    self.round_end = self.t - t0
        codes = (ctypes.c_int32 * 8)(*([-99] * 8))
        self.lib.ads_bus_begin_tick(self.buf, ctypes.c_uint32(self.t), codes)
        return {c: codes[c] for _a, _m, chs in self.layout for c in chs}, self.round_end


BOARD_BUS1 = [(0x48, [0], [0]), (0x49, [0], [1]), (0x4A, [0], [2])]  # board/sensors.c
BOARD_BUS3 = [(0x48, [0], [3]), (0x49, [0], [4])]
TABLE_BUS = [(0x48, [0, 1, 2], [0, 1, 2]), (0x49, [0, 1], [3, 4])]  # hand_urdf.channels: one bus, 2 ADCs


def run_rounds(bus: Bus, n: int) -> List[Tuple[Dict[int, int], Optional[int]]]:
    """n ticks; the input code of channel c in round k is 100 k + 10 c + 7, so a stale code shows."""
    out = []
    for k in range(n):
        bus.set_inputs(lambda c, k=k: 100 * k + 10 * c + 7)
        out.append(bus.run_tick())
    return out


@pytest.mark.parametrize("layout", [BOARD_BUS1, BOARD_BUS3])
@pytest.mark.parametrize("conv_us", [CONV_US, 1.1e6 / 3300 + 20])  # nominal, and the oscillator 10 % slow
def test_the_boards_layout_reads_every_channel_fresh_within_the_tick_at_400_khz(lib, layout, conv_us):
    bus = Bus(lib, 400e3, layout, conv_us)
    rounds = run_rounds(bus, 4)
    for k in range(4):  # the round that ran during tick k, handed out at the start of tick k + 1
        codes, end = rounds[k]
        assert codes == {c: 100 * k + 10 * c + 7 for _a, _m, chs in layout for c in chs}
        # bus time: n Config writes (38 bits) and n reads (47 bits) at 2.5 us per bit, and the 364 us wait
        n = len(layout)
        assert end is not None and end <= 1000 - 150  # 95 + 364 + 117.5 n us (+ the 10 us steps): >= 150 us spare
        assert end >= 38 * 2.5 + 364 + n * 47 * 2.5  # no read before its conversion's wait
    assert lib.shim_n_nack(bus.buf) == 0 and lib.shim_n_late(bus.buf) == 0
    assert all(d.n_conv == 4 for d in bus.ads.values())  # one conversion per device per round


@pytest.mark.parametrize("hz,done", [(400e3, (0, 3)), (1e6, (0, 1, 3))])
def test_the_channel_tables_multiplexed_adcs_do_not_fit_a_tick_and_fail_not_stale(lib, hz, done):
    """hand_urdf.channels' two ADS1015s, 3 + 2 conversions back to back per tick on one bus: a slot is a
    Config write, the 364 us wait and a read (212.5 us of bus at 400 kHz, 85 us at 1 MHz), so ADC 0's three
    slots need >= 3 x (364 + 85) us even at 1 MHz. What does not complete is the failure value."""
    bus = Bus(lib, hz, TABLE_BUS)
    rounds = run_rounds(bus, 4)
    for k in range(4):
        codes, end = rounds[k]
        assert end is None  # the round never completes within the tick
        assert {c for c in range(5) if codes[c] != FAIL} == set(done)
        assert all(codes[c] == 100 * k + 10 * c + 7 for c in done)  # what completed is this round's
    assert lib.shim_n_late(bus.buf) == 4


def test_the_round_still_fits_when_the_ticks_work_holds_off_the_poll_for_100_us(lib):
    """The idle loop polls the scheduler only after the tick's work (the core's goal: <= 5000 instructions
    per tick for the hand, ~10 us at 600 MHz); even 100 us of it leaves the round inside the tick."""
    bus = Bus(lib, 400e3, BOARD_BUS1)
    for k in range(3):
        bus.set_inputs(lambda c, k=k: 100 * k + 10 * c + 7)
        codes, end = bus.run_tick(busy_us=100)
        assert codes == {c: 100 * k + 10 * c + 7 for c in (0, 1, 2)} and end is not None and end <= 900


def test_an_absent_adc_fails_its_channel_only_and_the_bus_carries_on(lib):
    bus = Bus(lib, 400e3, BOARD_BUS1, present=[0x48, 0x4A])  # middle's ADS1015 does not answer
    for k, (codes, end) in enumerate(run_rounds(bus, 3)):
        assert codes == {0: 100 * k + 7, 1: FAIL, 2: 100 * k + 27}
        assert end is not None
    assert lib.shim_n_nack(bus.buf) == 3  # one NACKed Config write in each of the three rounds


def test_a_stuck_bus_fails_the_round_resets_the_master_and_the_next_tick_recovers(lib):
    bus = Bus(lib, 400e3, BOARD_BUS1)
    run_rounds(bus, 2)
    bus.set_inputs(lambda c: 500 + c)
    bus.model.stuck = True  # a device holds SDA low mid-round: no transaction completes
    resets = bus.model.resets
    codes, end = bus.run_tick()
    assert end is None and bus.model.resets == resets + 1  # cut at the tick, the master reset
    assert codes == {0: FAIL, 1: FAIL, 2: FAIL}  # the round that was cut: nothing stale handed out
    bus.set_inputs(lambda c: 600 + c)
    codes, end = bus.run_tick()
    assert codes == {0: 600, 1: 601, 2: 602} and end is not None


def test_a_bus_too_slow_for_the_round_fails_what_did_not_complete(lib):
    bus = Bus(lib, 200e3, BOARD_BUS1)  # 5 us per bit: three Config writes take 570 us
    for k, (codes, end) in enumerate(run_rounds(bus, 3)):
        done = [c for c in (0, 1, 2) if codes[c] != FAIL]
        assert end is None and done == [0]  # only the first device's read (570..805 us) fits the tick
        assert codes[0] == 100 * k + 7


def test_negative_single_ended_codes_clamp_to_zero_and_full_scale_is_2047(lib):
    bus = Bus(lib, 400e3, BOARD_BUS3)
    codes = [bus.set_inputs(lambda c: {3: -3, 4: 2047}[c]) or bus.run_tick()[0] for _ in range(2)][1]
    assert codes == {3: 0, 4: 2047}
