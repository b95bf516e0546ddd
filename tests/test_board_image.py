"""The Teensy 4.1 board image and the core under emulation (issue 12 item 5).

* The image's boot layout, read back from the linked ELF (parsed with ``struct``): the FlexSPI NOR
  configuration block at 0x60000000 with its "FCFB" tag, the image vector table at 0x60001000 (tag 0xD1,
  length 32, version 4.x; its entry, self and boot-data pointers), the boot data (start, length, plugin), the
  Cortex-M7 vector table (initial SP in DTCM, Thumb handlers inside the image) and the RAM budget of the
  core's state (8 KB of DTCM, the target build's goal). Addresses and fields: i.MX RT1060 Reference Manual
  rev. 3, 9.6.3 and 9.7.1; ARMv7-M ARM B1.5.3 (vector table).
* The host command frame parser (src/psf_frame.c), built with the host cc and driven through ctypes.
* The core built for Cortex-M7 with the target's FP flags, run under ``qemu-system-arm -M mps2-an500`` on
  recorded traces: its per-tick outputs equal the host build's bit for bit, and the host's events equal the
  Python golden model's.
"""

from __future__ import annotations

import ctypes
import functools
import shutil
import struct
import subprocess
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pytest

from firmware_port.trace_io import Trace, replay, write_binary
from policies.reference_tables import build_tables
from policies.state_machine import FingerStateMachine

FW = Path(__file__).resolve().parents[1] / "firmware_port"
GOLDEN = sorted((Path(__file__).resolve().parent / "golden").glob("*.npz"))
ARM = shutil.which("arm-none-eabi-gcc") is not None
QEMU = shutil.which("qemu-system-arm") is not None
needs_arm = pytest.mark.skipif(not ARM, reason="arm-none-eabi-gcc missing (scripts/test.sh installs gcc-arm-none-eabi)")
needs_qemu = pytest.mark.skipif(not (ARM and QEMU),
                                reason="arm-none-eabi-gcc or qemu-system-arm missing (scripts/test.sh installs them)")

FLASH = 0x60000000
FLASH_LEN = 7932 * 1024  # 7936 KB below the EEPROM area, less the calibration sector
CALIB = 0x607BF000  # board/calrec.h CALREC_ADDR: its own 4 KB sector
DTCM = 0x20000000
DTCM_LEN = 128 * 1024  # board/reset.S sets the FlexRAM split 128/128/256 KB
CORE_RAM_GOAL = 8 * 1024  # the target build's RAM goal for the core's state (test_firmware_build)


def make(target: str, build: Path, **var: str) -> subprocess.CompletedProcess:
    args = ["make", "-s", "-C", str(FW), target, f"BUILD={build}"] + [f"{k}={v}" for k, v in var.items()]
    return subprocess.run(args, capture_output=True, text=True, timeout=180)


# ----------------------------------------------------------------------------- a small ELF32 reader
class Elf:
    """Sections and symbols of a little-endian ELF32 file (the fields this test needs)."""

    def __init__(self, path: Path) -> None:
        self.data = path.read_bytes()
        d = self.data
        assert d[:4] == b"\x7fELF" and d[4] == 1 and d[5] == 1, "not a little-endian ELF32"
        self.machine = struct.unpack_from("<H", d, 18)[0]
        self.entry = struct.unpack_from("<I", d, 24)[0]
        shoff, = struct.unpack_from("<I", d, 32)
        shentsize, shnum, shstrndx = struct.unpack_from("<HHH", d, 46)
        raw = [struct.unpack_from("<IIIIIIIIII", d, shoff + i * shentsize) for i in range(shnum)]
        strtab = raw[shstrndx]
        self.sections: Dict[str, Tuple[int, int, int, int]] = {}  # name -> (type, addr, offset, size)
        for name, typ, _flags, addr, off, size, *_ in raw:
            self.sections[self._str(strtab[4], name)] = (typ, addr, off, size)
        self.symbols: Dict[str, Tuple[int, int]] = {}  # name -> (value, size)
        for sh in raw:
            if sh[1] == 2:  # SHT_SYMTAB
                link = raw[sh[6]][4]
                for i in range(sh[5] // 16):
                    name, value, size, _info, _other, _shndx = struct.unpack_from("<IIIBBH", d, sh[4] + 16 * i)
                    if name:
                        self.symbols[self._str(link, name)] = (value, size)

    def _str(self, table_off: int, idx: int) -> str:
        end = self.data.index(b"\0", table_off + idx)
        return self.data[table_off + idx:end].decode()

    def read(self, addr: int, n: int) -> bytes:
        """n bytes at a virtual address inside one PROGBITS section."""
        for typ, a, off, size in self.sections.values():
            if typ == 1 and a <= addr and addr + n <= a + size:
                return self.data[off + addr - a:off + addr - a + n]
        raise KeyError(f"0x{addr:08x}+{n} is in no loaded section")

    def words(self, addr: int, n: int) -> Tuple[int, ...]:
        return struct.unpack(f"<{n}I", self.read(addr, 4 * n))


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    build = tmp_path_factory.mktemp("board_image")
    r = make("image", build)
    assert r.returncode == 0, r.stdout + r.stderr
    return Elf(build / "image" / "psf_teensy41.elf"), r.stdout


def text_range(elf: Elf) -> Tuple[int, int]:
    _, addr, _, size = elf.sections[".text"]
    return addr, addr + size


@needs_arm
def test_image_links_libc_free_with_a_size_report_inside_the_regions(image):
    elf, report = image
    assert elf.machine == 40  # EM_ARM
    flash = int(report.split("region FLASH used ")[1].split()[0])
    dtcm = int(report.split("region DTCM used ")[1].split()[0])
    assert 0 < flash <= FLASH_LEN and 0 < dtcm <= DTCM_LEN
    # the five channels' tables are float32 constants in flash, not copied into RAM
    assert elf.sections[".data"][3] == 0 and flash > 32 * 1024
    # linked with -nostdlib: no libc, no libgcc (soft-float helpers included) could have been pulled in
    assert not [s for s in elf.symbols if s.startswith(("__aeabi_f", "__aeabi_d", "mem", "__addsf", "sqrtf"))]


@needs_arm
def test_flexspi_nor_config_block_at_the_flash_start(image):
    elf, _ = image
    _, addr, _, size = elf.sections[".flashconfig"]
    assert addr == FLASH and size == 512  # RM 9.6.3.1: 448-byte FlexSPI block + 64-byte serial NOR block
    assert elf.read(FLASH, 4) == b"FCFB"
    version, = elf.words(FLASH + 0x04, 1)
    assert version >> 24 == ord("V")
    device, = elf.words(FLASH + 0x44, 1)
    assert device & 0xFF == 1 and (device >> 8) & 0xFF == 4  # serial NOR, quad pads
    assert elf.words(FLASH + 0x50, 1)[0] == 8 * 1024 * 1024  # the Teensy 4.1's 8 MB flash on port A1
    lut0, = elf.words(FLASH + 0x80, 1)
    op, pads, operand = (lut0 >> 10) & 0x3F, (lut0 >> 8) & 0x3, lut0 & 0xFF
    assert (op, pads, operand) == (0x01, 0, 0xEB)  # read sequence starts with CMD_SDR 0xEB (quad I/O read)
    page, sector = elf.words(FLASH + 0x1C0, 2)
    assert (page, sector) == (256, 4096)


@needs_arm
def test_image_vector_table_and_boot_data_at_their_documented_addresses(image):
    elf, _ = image
    ivt = FLASH + 0x1000
    assert elf.sections[".ivt"][1] == ivt
    header, entry, _r1, dcd, boot_data, self_ptr, csf, _r2 = elf.words(ivt, 8)
    assert header & 0xFF == 0xD1  # tag
    assert ((header >> 8) & 0xFF) << 8 | (header >> 16) & 0xFF == 32  # length, big endian
    assert 0x40 <= header >> 24 <= 0x4F  # HAB version 4.x
    assert self_ptr == ivt and dcd == 0 and csf == 0
    lo, hi = text_range(elf)
    assert entry & 1 and lo <= entry - 1 < hi  # Thumb code inside the image
    assert entry == elf.symbols["psf_reset_handler"][0] | 1 == elf.entry
    assert ivt + 32 <= boot_data < ivt + elf.sections[".ivt"][3]
    start, length, plugin = elf.words(boot_data, 3)
    assert start == FLASH and plugin == 0
    end = max(a + s for t, a, _o, s in elf.sections.values() if t == 1 and FLASH <= a < FLASH + FLASH_LEN)
    assert end - FLASH <= length <= FLASH_LEN  # the ROM's image covers every byte the ELF puts in flash


@needs_arm
def test_cortex_m7_vector_table(image):
    elf, _ = image
    vt, _ = elf.symbols["psf_vectors"]
    assert vt % 1024 == 0 and FLASH < vt < FLASH + FLASH_LEN  # VTOR alignment for 16 + 160 entries
    words = elf.words(vt, 16 + 160)
    sp = words[0]
    assert DTCM < sp <= DTCM + DTCM_LEN and sp % 8 == 0 and sp == elf.symbols["__stack_top"][0]
    lo, hi = text_range(elf)
    reserved = {7, 8, 9, 10, 13}
    for i, h in enumerate(words[1:], start=1):
        if i in reserved:
            assert h == 0
        else:
            assert h & 1 and lo <= h - 1 < hi, f"vector {i}: 0x{h:08x}"
    assert words[1] == elf.symbols["psf_reset_handler"][0] | 1
    assert words[15] == elf.symbols["board_systick_isr"][0] | 1  # the 1 kHz tick
    assert words[16 + 25] == elf.symbols["board_lpuart6_isr"][0] | 1  # LPUART6: the host link
    assert words[16 + 81] == elf.symbols["board_gpio1_hi_isr"][0] | 1  # GPIO1 16..31: the encoder lines


@needs_arm
def test_the_calibration_record_has_its_own_flash_sector_outside_the_image(image):
    elf, report = image
    typ, addr, _off, size = elf.sections[".calib"]
    assert (typ, addr, size) == (8, CALIB, 4096)  # SHT_NOBITS: reserved, never written by flashing the image
    assert CALIB == FLASH + FLASH_LEN and CALIB + 4096 == FLASH + 7936 * 1024  # the last sector below EEPROM
    assert CALIB % 4096 == 0  # one erase sector of the W25Q64JV
    assert elf.symbols["__calib_start"][0] == CALIB  # what board/sensors.c reads
    end = max(a + s for t, a, _o, s in elf.sections.values() if t == 1 and FLASH <= a < CALIB)
    assert end <= CALIB
    assert "region CALIB 4096 bytes at 0x607bf000" in report


@needs_arm
def test_the_cores_state_is_in_dtcm_bss_within_the_ram_budget(image):
    elf, _ = image
    _, bss, _, bss_size = elf.sections[".bss"]
    assert bss == DTCM
    state = {n: v for n, v in elf.symbols.items() if n.split(".")[0] in ("hand", "gout") and "." in n}
    assert len(state) == 2, state  # main's two statics: the hand and its output record
    for addr, size in state.values():
        assert bss <= addr and addr + size <= bss + bss_size
    assert sum(size for _, size in state.values()) <= CORE_RAM_GOAL


# ----------------------------------------------------------------------------- host command frame
class Frame(ctypes.Structure):
    _fields_ = [("cmd", ctypes.c_uint8), ("len", ctypes.c_uint8), ("payload", ctypes.c_uint8 * 16)]


class Parser(ctypes.Structure):
    _fields_ = [("stage", ctypes.c_uint8), ("got", ctypes.c_uint8), ("crc", ctypes.c_uint8), ("cur", Frame),
                ("n_ok", ctypes.c_uint32), ("n_rejected", ctypes.c_uint32)]


class Link(ctypes.Structure):
    _fields_ = [("seen", ctypes.c_bool), ("last_frame", ctypes.c_uint32)]


PENDING, OK, BAD_CRC, BAD_LEN, BAD_VALUE = range(5)
FINGERS, CMC, HAND, HEARTBEAT = 0x01, 0x02, 0x03, 0x04
TIMEOUT = 100  # PSF_LINK_TIMEOUT_TICKS


@pytest.fixture(scope="module")
def frame_lib(tmp_path_factory):
    out = tmp_path_factory.mktemp("frame") / "libpsf_frame.so"
    cc = shutil.which("cc") or "gcc"
    r = subprocess.run([cc, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wconversion", "-Wshadow",
                        "-O2", "-shared", "-fPIC", f"-I{FW / 'include'}", str(FW / "src" / "psf_frame.c"), "-o",
                        str(out)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lib = ctypes.CDLL(str(out))
    lib.psf_crc8.restype = ctypes.c_uint8
    lib.psf_crc8.argtypes = [ctypes.c_uint8, ctypes.c_char_p, ctypes.c_uint32]
    lib.psf_frame_feed.restype = ctypes.c_int
    lib.psf_frame_feed.argtypes = [ctypes.POINTER(Parser), ctypes.c_uint8, ctypes.POINTER(Frame)]
    lib.psf_frame_encode.restype = ctypes.c_uint32
    lib.psf_frame_encode.argtypes = [ctypes.c_uint8, ctypes.c_char_p, ctypes.c_uint8, ctypes.c_char_p]
    lib.psf_link_outputs_allowed.restype = ctypes.c_bool
    lib.psf_link_frame.argtypes = [ctypes.POINTER(Link), ctypes.c_uint32]
    lib.psf_link_outputs_allowed.argtypes = [ctypes.POINTER(Link), ctypes.c_uint32]
    return lib


def crc8_ref(data: bytes) -> int:
    """CRC-8/SMBUS written independently of the C (polynomial 0x07, init 0, MSB first)."""
    crc = 0
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def frame_ref(cmd: int, payload: bytes) -> bytes:
    body = bytes([cmd, len(payload)]) + payload
    return b"\xA5\x5A" + body + bytes([crc8_ref(body)])


def feed(lib, parser: Parser, data: bytes) -> List[Tuple[int, bytes]]:
    """Every non-pending status with the frame's (cmd, payload) for OK."""
    out = []
    f = Frame()
    for b in data:
        s = lib.psf_frame_feed(ctypes.byref(parser), b, ctypes.byref(f))
        if s != PENDING:
            out.append((s, bytes([f.cmd]) + bytes(f.payload[:f.len]) if s == OK else b""))
    return out


def new_parser(lib) -> Parser:
    p = Parser()
    lib.psf_frame_parser_init(ctypes.byref(p))
    return p


def test_crc8_is_the_catalogued_smbus_crc(frame_lib):
    assert frame_lib.psf_crc8(0, b"123456789", 9) == 0xF4  # CRC-8/SMBUS check value (reveng catalogue)
    rng = np.random.default_rng(3)
    for n in (0, 1, 5, 18):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert frame_lib.psf_crc8(0, data, n) == crc8_ref(data)


def test_good_frames_decode_and_encode_to_the_documented_bytes(frame_lib):
    lib = frame_lib
    cases = [(FINGERS, bytes([1, 0, 2, 3, 4])), (CMC, bytes([1]) + struct.pack("<i", -1910)), (HAND, bytes([1])),
             (HEARTBEAT, b"")]
    for cmd, payload in cases:
        buf = ctypes.create_string_buffer(21)
        n = lib.psf_frame_encode(cmd, payload, len(payload), buf)
        assert buf.raw[:n] == frame_ref(cmd, payload)
    p = new_parser(lib)
    stream = b"\x00\x13\xA5" + b"".join(frame_ref(c, pl) for c, pl in cases)  # noise, a lone sync byte first
    assert feed(lib, p, stream) == [(OK, bytes([c]) + pl) for c, pl in cases]
    assert p.n_ok == 4 and p.n_rejected == 0


def test_bad_crc_wrong_length_and_out_of_range_values_are_dropped_and_the_parser_resyncs(frame_lib):
    lib = frame_lib
    good = frame_ref(FINGERS, bytes([1, 1, 1, 1, 1]))
    bad_crc = good[:-1] + bytes([good[-1] ^ 0x01])
    bad_len = frame_ref(HAND, bytes([1, 0]))  # HAND carries one byte
    unknown = frame_ref(0x7E, b"")
    bad_value = frame_ref(FINGERS, bytes([1, 0, 5, 0, 0]))  # 5 is no psf_command_t
    bad_hand = frame_ref(HAND, bytes([6]))  # 6 is no psf_hand_command_t
    bad_enable = frame_ref(CMC, bytes([2, 0, 0, 0, 0]))
    p = new_parser(lib)
    got = feed(lib, p, bad_crc + good + bad_len + good + unknown + good + bad_value + bad_hand + bad_enable + good)
    statuses = [s for s, _ in got]
    assert statuses == [BAD_CRC, OK, BAD_LEN, OK, BAD_LEN, OK, BAD_VALUE, BAD_VALUE, BAD_VALUE, OK]
    assert p.n_ok == 4 and p.n_rejected == 6


def test_a_truncated_frame_never_yields_a_frame(frame_lib):
    lib = frame_lib
    good = frame_ref(CMC, bytes([1]) + struct.pack("<i", 1206))
    for cut in range(1, len(good)):
        p = new_parser(lib)
        assert feed(lib, p, good[:cut]) == []  # nothing decided yet, and no frame
        # the next frame's first bytes complete the cut one, which then fails its CRC or length check;
        # from the frame after that on the stream is decoded again
        got = feed(lib, p, good + good)
        assert [s for s, _ in got][-1] == OK and all(s != OK for s, _ in got[:-2])
        assert p.n_ok >= 1


def test_random_bytes_never_crash_the_parser_and_every_frame_it_accepts_is_valid(frame_lib):
    lib = frame_lib
    rng = np.random.default_rng(11)
    p = new_parser(lib)
    data = rng.integers(0, 256, 50_000, dtype=np.uint8)
    data[rng.random(data.size) < 0.02] = 0xA5  # many false starts
    got = feed(lib, p, data.tobytes())
    for s, fr in got:
        if s == OK:
            cmd, payload = fr[0], fr[1:]
            assert {FINGERS: 5, CMC: 5, HAND: 1, HEARTBEAT: 0}[cmd] == len(payload)
            assert cmd != FINGERS or max(payload) <= 4
    assert p.n_ok + p.n_rejected == len(got)


def test_no_valid_frame_for_the_timeout_turns_the_outputs_off(frame_lib):
    lib = frame_lib
    link = Link()
    lib.psf_link_init(ctypes.byref(link))
    allowed = lambda t: lib.psf_link_outputs_allowed(ctypes.byref(link), t)  # noqa: E731
    assert not allowed(0) and not allowed(5000)  # no frame since reset: never drive
    lib.psf_link_frame(ctypes.byref(link), 1000)
    assert all(allowed(t) for t in range(1000, 1000 + TIMEOUT))
    assert not allowed(1000 + TIMEOUT) and not allowed(1000 + 10 * TIMEOUT)
    # modular: a frame just before the uint32 wrap keeps the link alive across it, and times out after it
    t0 = 2**32 - 30
    lib.psf_link_frame(ctypes.byref(link), t0)
    assert allowed(2**32 - 1) and allowed(0) and allowed(TIMEOUT - 31)
    assert not allowed(TIMEOUT - 30)
    # only a valid frame refreshes the link: the board calls psf_link_frame on PSF_FRAME_OK alone
    p = new_parser(lib)
    assert all(s != OK for s, _ in feed(lib, p, frame_ref(HAND, bytes([9])) + frame_ref(FINGERS, b"\x01")))


# ----------------------------------------------------------------------------- the board main on the host
# board/main.c and board/hal.c unchanged, over board/sim_board.c (scenarios and plant in its docstring)
LAST_HEARTBEAT = 290  # sim_board.c's "link" scenario: the host's last frame before its silence
FAULT_TICK_GAP = 17
LINK_OK, INIT_FAULT = 0x01, 0x02


@pytest.fixture(scope="module")
def board_sim(tmp_path_factory):
    build = tmp_path_factory.mktemp("board_sim")
    r = make("boardsim", build)
    assert r.returncode == 0, r.stdout + r.stderr
    return build / "host" / "psf_board_sim"


def run_sim(sim: Path, scenario: str) -> dict:
    r = subprocess.run([str(sim)], capture_output=True, text=True, timeout=60,
                       env={"PSF_SIM_SCENARIO": scenario, "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    assert "bad_frames=0 " in r.stdout  # every STATUS and EVENT frame the board sent has its length and CRC
    out: dict = {"drive": [], "events": [], "status": []}
    for line in r.stdout.splitlines():
        p = line.split()
        if p[0] == "D":
            out["drive"].append((int(p[1]), int(p[2]), float(p[3])))
        elif p[0] == "E":
            out["events"].append((int(p[1]), int(p[2]), int(p[3])))
        elif p[0] == "S":
            out["status"].append((int(p[1]), int(p[2])))
        elif p[0] == "SUMMARY":
            out.update({k: int(v) for k, v in (kv.split("=") for kv in p[1:])})
    return out


def test_board_main_drives_only_while_host_frames_arrive_and_stops_the_finger_on_a_lost_link(board_sim):
    o = run_sim(board_sim, "link")
    assert o["first_drive"] == 10  # the START frame's tick: latched and applied in the same tick
    assert o["drive"][0] == (10, 0, 1.0)  # channel 0 at full duty (FREE_FLEXION)
    # the last valid frame at 290: outputs allowed through 290 + 99, off from 290 + TIMEOUT on
    assert o["last_drive"] == LAST_HEARTBEAT + TIMEOUT - 1
    assert (LAST_HEARTBEAT + TIMEOUT, 0, 0.0) in o["drive"]
    # the link is back from 450, but the drop sent STOP: the finger does not resume by itself
    assert all(t < LAST_HEARTBEAT + TIMEOUT for t, _c, d in o["drive"] if d != 0.0)
    flags = {t: f for t, f in o["status"]}
    assert flags[LAST_HEARTBEAT + 90] & LINK_OK and not flags[LAST_HEARTBEAT + TIMEOUT] & LINK_OK
    assert flags[500] & LINK_OK
    assert o["done"] == o["ticks"] == 600 and o["wdog"] == 0  # fed once per tick, started before the first


def test_board_main_never_drives_without_a_host(board_sim):
    o = run_sim(board_sim, "silent")
    assert o["first_drive"] == -1 and o["drive"] == []
    assert all(not f & LINK_OK for _t, f in o["status"])


@pytest.mark.parametrize("scenario", ["fpscr", "badcal", "norec", "badcrc"])
def test_board_main_keeps_outputs_off_on_an_init_failure_and_still_feeds_the_watchdog(board_sim, scenario):
    # fpscr: psf_hal_init fails; badcal: psf_hand_init refuses a NaN slope; norec / badcrc: the calibration
    # sector is erased / its record corrupt (board_sensors_init, board/calrec.c)
    o = run_sim(board_sim, scenario)
    assert o["first_drive"] == -1 and o["drive"] == []  # even with the host's START frame at tick 10
    assert o["status"] and all(f & INIT_FAULT for _t, f in o["status"])
    assert o["done"] == o["ticks"] and o["wdog"] == 0  # deliberately fed: no reset loop (board/main.c)


def test_a_tick_overrun_is_counted_skipped_and_faults_the_core_on_the_gap(board_sim):
    o = run_sim(board_sim, "overrun")
    assert o["overruns"] == 1 and o["done"] == o["ticks"] - 1  # tick 201 never ran
    assert (202, 0, FAULT_TICK_GAP) in o["events"]  # the started finger sees 200 -> 202
    assert o["last_drive"] == 200 and (202, 0, 0.0) in o["drive"]


# ----------------------------------------------------------------------------- the core under QEMU
@pytest.fixture(scope="module")
def qemu_build(tmp_path_factory):
    build = tmp_path_factory.mktemp("qemu")
    r = make("qemu", build)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "core undefined symbols: none" in r.stdout
    return build / "qemu"


def run_both(qb: Path, trace: Path, tmp: Path) -> Tuple[bytes, bytes]:
    host_out, m7_out = tmp / "host.out", tmp / "m7.out"
    r = subprocess.run([str(qb / "psf_replay_host"), str(trace), str(host_out)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(["qemu-system-arm", "-M", "mps2-an500", "-nographic", "-monitor", "none", "-serial", "none",
                        "-semihosting-config",
                        f"enable=on,target=native,arg=psf_replay_m7,arg={trace},arg={m7_out}",
                        "-kernel", str(qb / "psf_replay_m7.elf")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    return host_out.read_bytes(), m7_out.read_bytes()


def decode(out: bytes) -> Tuple[int, List[List[Tuple[int, int, List[Tuple[int, int]]]]]]:
    """qemu/psf_replay.h's records: per tick and channel (duty bits, state, events)."""
    w = np.frombuffer(out, dtype="<u4")
    assert w[0] == 0x4F465350 and w[1] == 1
    mode, ch, ticks = int(w[2]), int(w[3]), int(w[4])
    i, rows = 5, []
    for _ in range(ticks):
        row = []
        for _c in range(ch):
            duty, state, n = int(w[i]), int(w[i + 1]), int(w[i + 2])
            ev = [(int(w[i + 3 + 2 * j]), int(w[i + 4 + 2 * j])) for j in range(n)]
            i += 3 + 2 * n + 1 + 14
            row.append((duty, state, ev))
        i += mode  # the CMC duty in hand mode
        rows.append(row)
    assert i == w.size
    return ticks, rows


@functools.lru_cache(maxsize=None)
def tables():
    return build_tables()


@needs_qemu
def test_the_core_is_built_for_the_m7_fpu(qemu_build):
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(qemu_build / "psf_core.o")], capture_output=True,
                         text=True, timeout=60).stdout
    for insn in ("vadd.f32", "vmul.f32", "vdiv.f32", "vsqrt.f32", "vcmpe.f32"):
        assert insn in dis, insn  # hardware single precision, not soft-float helpers
    assert "__aeabi_" not in dis and "bl\tsqrtf" not in dis
    nm = subprocess.run(["arm-none-eabi-nm", "-u", str(qemu_build / "psf_core.o")], capture_output=True, text=True)
    assert nm.stdout.strip() == ""


PYTHON_CHECKED = ("disturbance_extension", "table3_adaptive_soft6", "table3_distal_only_rigid")


@needs_qemu
def test_golden_traces_under_qemu_match_the_host_bit_for_bit(qemu_build, tmp_path):
    for path in GOLDEN:
        tr = Trace.load(path)
        write_binary(tr, tmp_path / "t.bin")
        host, m7 = run_both(qemu_build, tmp_path / "t.bin", tmp_path)
        assert host == m7, path.stem  # float bits of every duty and estimate, every state and event
        ticks, rows = decode(host)
        assert ticks == tr.codes.size
        if path.stem not in PYTHON_CHECKED:
            continue
        # and the output is the core's real run: the events and duties are the Python golden model's (three
        # traces; test_firmware_build compares the host build's events on all of them)
        py = replay(tr, FingerStateMachine, tables(), every_tick=False)
        assert [e for r in rows for e in r[0][2]] == [(t, int(e)) for t, e in py.events], path.stem
        duty_bits = np.array([r[0][0] for r in rows], dtype=np.uint32)
        assert np.array_equal(duty_bits, np.asarray(py.duty, dtype=np.float32).view(np.uint32)), path.stem


@needs_qemu
def test_the_whole_hand_across_the_tick_wrap_under_qemu_matches_the_host(qemu_build, tmp_path):
    tr = Trace.load(GOLDEN[0])
    write_binary(tr, tmp_path / "h.bin", hand=True)
    host, m7 = run_both(qemu_build, tmp_path / "h.bin", tmp_path)
    assert host == m7
    ticks, rows = decode(host)
    assert ticks == tr.codes.size and len(rows[0]) == 5
    # one finger with its ticks starting 300 before the uint32 wrap (the 4 bytes numpy writes for the int32
    # of the same residue): modular tick arithmetic on the M7 as on the host, and no fault from the wrap
    shift = 2**32 - 300
    wrapped = ((tr.ticks + shift) % 2**32).astype(np.int64)
    tw = Trace(tr.codes, tr.counts, np.where(wrapped >= 2**31, wrapped - 2**32, wrapped), tr.commands, tr.pause,
               tr.calibration, tr.metres_per_count, tr.thresholds, tr.preload, tr.name)
    write_binary(tw, tmp_path / "w.bin")
    host_w, m7_w = run_both(qemu_build, tmp_path / "w.bin", tmp_path)
    assert host_w == m7_w
    write_binary(tr, tmp_path / "t.bin")
    host_t, _ = run_both(qemu_build, tmp_path / "t.bin", tmp_path)
    _, rw = decode(host_w)
    _, rt = decode(host_t)
    assert [(d, s) for (d, s, _e), in rw] == [(d, s) for (d, s, _e), in rt]  # same run, shifted ticks
    assert [(t - shift) % 2**32 for r in rw for t, _ in r[0][2]] == [t for r in rt for t, _ in r[0][2]]
