/*
 * Bare-metal Cortex-M4F under qemu-system-arm -M mps2-an386 (4 MB of code
 * memory at 0x0, 4 MB of RAM at 0x20000000), with newlib's rdimon crt0
 * (semihosting). qemu loads every section at its load address and nothing
 * copies .data from flash, so .data sits in RAM with its load address equal
 * to its run address (no AT(...)). The vector table must be first, at 0.
 */
ENTRY(reset_handler)

MEMORY
{
    CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > CODE

    .text :
    {
        *(.text .text.*)
        KEEP(*(.init))
        KEEP(*(.fini))
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > CODE

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > CODE
    .ARM.exidx :
    {
        PROVIDE_HIDDEN(__exidx_start = .);
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
        PROVIDE_HIDDEN(__exidx_end = .);
    } > CODE

    .preinit_array :
    {
        PROVIDE_HIDDEN(__preinit_array_start = .);
        KEEP(*(.preinit_array))
        PROVIDE_HIDDEN(__preinit_array_end = .);
    } > CODE
    .init_array :
    {
        PROVIDE_HIDDEN(__init_array_start = .);
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array))
        PROVIDE_HIDDEN(__init_array_end = .);
    } > CODE
    .fini_array :
    {
        PROVIDE_HIDDEN(__fini_array_start = .);
        KEEP(*(SORT(.fini_array.*)))
        KEEP(*(.fini_array))
        PROVIDE_HIDDEN(__fini_array_end = .);
    } > CODE

    .data : { *(.data .data.*) . = ALIGN(8); } > RAM

    .bss (NOLOAD) :
    {
        __bss_start__ = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(8);
        __bss_end__ = .;
    } > RAM

    /* newlib's sbrk grows the heap from `end`; the stack is at the top of RAM. */
    end = .;
    __end__ = .;
    PROVIDE(__stack = ORIGIN(RAM) + LENGTH(RAM));
}
