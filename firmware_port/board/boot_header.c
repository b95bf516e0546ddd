/* Boot headers the i.MX RT1062 boot ROM reads from the Teensy 4.1's QSPI flash (FlexSPI, mapped at
 * 0x60000000) before it runs a line of our code:
 *
 *   0x60000000  FlexSPI NOR configuration block, 512 bytes (RM rev. 3, 9.6.3.1 "FlexSPI Configuration
 *               block" and 9.6.3.2 "Serial NOR configuration block"; field layout as NXP's
 *               MCU Flashloader Reference Manual, table 8-2): how to read the flash in XIP mode.
 *   0x60001000  Image vector table, 32 bytes (RM 9.7.1 "Image Vector Table and Boot Data"): header
 *               (tag 0xD1, length 0x0020 big endian, version 0x41), entry, DCD, boot data, self, CSF.
 *   0x60001020  Boot data, 12 bytes: start of the image, its length, plugin flag.
 *
 * The addresses come from the linker script (board/teensy41.ld: .flashconfig at the start of FLASH,
 * .ivt at FLASH + 0x1000 as the RM requires for serial NOR boot); tests/test_board_image.py reads them
 * back from the ELF. The values for the Teensy's 8 MB W25Q64JV in quad SPI read mode (0xEB, 24-bit
 * address, 6 dummy clocks incl. the mode byte) are the ones PJRC's teensy4/bootdata.c feeds the same ROM;
 * the LUT is written here with the RM's instruction encoding (9.6.3.1, table "LUT instruction") instead
 * of as bare words. No DCD (the SDRAM-less board needs none), no HAB signature (CSF = 0: unsigned boot).
 */
#include <stdint.h>

/* Linker-script symbols: their addresses are the values (the image's end, its length). */
extern void psf_reset_handler(void);
extern const uint8_t __flash_start[];
extern const uint8_t __flash_image_len[];

/* One LUT instruction (16 bits): opcode in bits 15:10, pad count code in 9:8 (0: 1 pad, 1: 2, 2: 4, 3: 8),
 * operand in 7:0; two per 32-bit LUT word, the first in the low half. */
#define LUT_INSTR(op, pads, operand) ((uint32_t)(((op) << 10) | ((pads) << 8) | (operand)))
#define LUT_WORD(lo, hi) ((uint32_t)((lo) | ((hi) << 16)))
#define LUT_CMD_SDR 0x01u
#define LUT_RADDR_SDR 0x02u
#define LUT_MODE8_SDR 0x07u
#define LUT_READ_SDR 0x09u
#define LUT_DUMMY_SDR 0x0Cu
#define LUT_STOP 0x00u
#define PADS_1 0u
#define PADS_4 2u

/* Word indices (byte offset / 4) of the fields we set; every other word is 0 (reserved or unused). */
#define FCB_TAG (0x00u / 4u)
#define FCB_VERSION (0x04u / 4u)
#define FCB_CLK_CS (0x0Cu / 4u)      /* readSampleClkSrc, csHoldTime, csSetupTime, columnAddressWidth */
#define FCB_DEVICE (0x44u / 4u)      /* deviceType, sflashPadType, serialClkFreq, lutCustomSeqEnable */
#define FCB_SFLASH_A1 (0x50u / 4u)   /* flash size on port A1 [bytes] */
#define FCB_LUT (0x80u / 4u)         /* 64 words of sequences; sequence 0 (words 0..3) is the read */
#define FCB_PAGE_SIZE (0x1C0u / 4u)  /* serial NOR block from here */
#define FCB_SECTOR_SIZE (0x1C4u / 4u)
#define FCB_IPCMD_CLK (0x1C8u / 4u)
#define FCB_BLOCK_SIZE (0x1D0u / 4u)

__attribute__((section(".flashconfig"), used)) const uint32_t psf_flexspi_nor_config[128] = {
    [FCB_TAG] = 0x42464346u,     /* "FCFB", little endian */
    [FCB_VERSION] = 0x56010000u, /* 'V' 1.0.0 */
    /* read sample clock from the DQS pad loopback (1), CS hold 1 and setup 2 serial clocks */
    [FCB_CLK_CS] = 0x00020101u,
    /* serial NOR (1), quad pads (4), serialClkFreq code 6 (100 MHz), custom LUT sequences enabled */
    [FCB_DEVICE] = 0x01060401u,
    [FCB_SFLASH_A1] = 0x00800000u, /* 8 MB: the Teensy 4.1's flash */
    /* fast read quad I/O: command 0xEB on one pad, 24-bit address, mode byte, 4 dummy cycles, read */
    [FCB_LUT + 0u] = LUT_WORD(LUT_INSTR(LUT_CMD_SDR, PADS_1, 0xEBu), LUT_INSTR(LUT_RADDR_SDR, PADS_4, 24u)),
    [FCB_LUT + 1u] = LUT_WORD(LUT_INSTR(LUT_MODE8_SDR, PADS_4, 0xFFu), LUT_INSTR(LUT_DUMMY_SDR, PADS_4, 4u)),
    [FCB_LUT + 2u] = LUT_WORD(LUT_INSTR(LUT_READ_SDR, PADS_4, 1u), LUT_INSTR(LUT_STOP, PADS_1, 0u)),
    [FCB_PAGE_SIZE] = 256u,
    [FCB_SECTOR_SIZE] = 4096u,
    [FCB_IPCMD_CLK] = 1u,
    [FCB_BLOCK_SIZE] = 0x00010000u,
};

/* Boot data: pointer-typed so that each field is an address constant (strict C99); the length is a
 * linker symbol whose address is the byte count from the flash start to the end of the loaded image. */
typedef struct {
    const void *start;
    const void *length;
    uint32_t plugin; /* 0: a normal image, not a boot plugin */
} psf_boot_data_t;

typedef struct {
    uint32_t header;
    void (*entry)(void); /* first instruction: the reset handler (Thumb bit set) */
    uint32_t reserved1;
    const void *dcd;
    const psf_boot_data_t *boot_data;
    const void *self;
    const void *csf;
    uint32_t reserved2;
} psf_ivt_t;

__attribute__((section(".bootdata"), used)) const psf_boot_data_t psf_boot_data = {
    __flash_start, __flash_image_len, 0u};

/* header: tag 0xD1, length 0x0020 stored big endian (bytes D1 00 20), version 0x41 (RM 9.7.1.1) */
__attribute__((section(".ivt"), used)) const psf_ivt_t psf_ivt = {
    0x412000D1u, psf_reset_handler, 0u, 0, &psf_boot_data, &psf_ivt, 0, 0u};
