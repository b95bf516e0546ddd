/* QEMU mps2-an500 (ARM MPS2 + AN500 FPGA image, Cortex-M7): code in ZBT SSRAM1 at 0 (where the reset
 * vector table is read), data, .bss and stack in ZBT SSRAM2/3 at 0x20000000 (4 MB each; QEMU hw/arm/mps2.c
 * and ARM's AN500 application note memory map). */
MEMORY
{
    SSRAM1  (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    SSRAM23 (rw) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(qemu_vectors)

SECTIONS
{
    .vectors ORIGIN(SSRAM1) : { KEEP(*(.vectors)) } > SSRAM1
    .text : {
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > SSRAM1
    .data : ALIGN(4) {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > SSRAM23 AT> SSRAM1
    __data_load = LOADADDR(.data);
    .bss (NOLOAD) : ALIGN(4) {
        __bss_start = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > SSRAM23
    __stack_top = ORIGIN(SSRAM23) + LENGTH(SSRAM23);
    /DISCARD/ : { *(.ARM.exidx*) *(.ARM.extab*) *(.comment) }
}
