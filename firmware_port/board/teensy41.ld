/* Teensy 4.1 (i.MX RT1062) memory map for the hand image (make -C firmware_port image).
 * Regions (RM rev. 3, table 2-1 "System memory map"; PJRC's imxrt1062_t41.ld uses the same origins):
 *   FLASH  0x60000000  FlexSPI XIP window onto the 8 MB QSPI flash; the last 256 KB are the Teensy's
 *                      EEPROM emulation and recovery area, hence 7936 KB, of which the last 4 KB
 *                      sector is the calibration record's:
 *   CALIB  0x607BF000  4 KB    section .calib (NOLOAD): board/calrec.h's record, written once per board
 *                      (board/calrec.py makes its Intel hex), never by the image, so reflashing the firmware
 *                      keeps a board's calibration; one erase sector of the W25Q64JV (4 KB)
 *   ITCM   0x00000000  128 KB  } FlexRAM split set by board/reset.S (128/128/256 KB)
 *   DTCM   0x20000000  128 KB  } the core's state (.bss), .data and the stack: single-cycle, not cached
 *   OCRAM2 0x20200000  512 KB  dedicated OCRAM (unused: nothing here needs it)
 * Boot layout: the FlexSPI configuration block at FLASH + 0, the IVT at FLASH + 0x1000 and the boot data
 * right after it (RM 9.6.3, 9.7.1); the vector table at the next 1 KB boundary (VTOR alignment for 176
 * entries: the next power of two above 704 bytes). Code runs from flash (XIP). */
MEMORY
{
    FLASH  (rx) : ORIGIN = 0x60000000, LENGTH = 7932K
    CALIB  (r)  : ORIGIN = 0x607BF000, LENGTH = 4K
    ITCM  (rwx) : ORIGIN = 0x00000000, LENGTH = 128K
    DTCM  (rw)  : ORIGIN = 0x20000000, LENGTH = 128K
    OCRAM2 (rw) : ORIGIN = 0x20200000, LENGTH = 512K
}

ENTRY(psf_reset_handler)

SECTIONS
{
    .flashconfig ORIGIN(FLASH) : {
        __flash_start = .;
        KEEP(*(.flashconfig))
    } > FLASH

    .ivt ORIGIN(FLASH) + 0x1000 : {
        KEEP(*(.ivt))
        KEEP(*(.bootdata))
    } > FLASH

    .vectors : ALIGN(1024) {
        KEEP(*(.vectors))
    } > FLASH

    .text : {
        *(.startup)
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .data : ALIGN(4) {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > DTCM AT> FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(4) {
        __bss_start = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > DTCM

    /* the stack fills the rest of DTCM, down from its top; at least 8 KB of it (the core's worst path
     * is far less: see the .su files of the target build) */
    __stack_top = ORIGIN(DTCM) + LENGTH(DTCM);
    __stack_min = 8K;
    ASSERT(__bss_end + __stack_min <= __stack_top, "DTCM: .data + .bss leave less than 8 KB of stack")

    __flash_image_len = LOADADDR(.data) + SIZEOF(.data) - ORIGIN(FLASH);

    .calib ORIGIN(CALIB) (NOLOAD) : {
        __calib_start = .;
        . += LENGTH(CALIB);
    } > CALIB
    ASSERT(__calib_start == 0x607BF000, "the calibration sector moved: board/calrec.h CALREC_ADDR")

    /DISCARD/ : { *(.ARM.exidx*) *(.ARM.extab*) *(.comment) }
}
