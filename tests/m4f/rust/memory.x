/* qemu-system-arm -M mps2-an386: 4 MB of code memory at 0, 4 MB of RAM. */
MEMORY
{
    FLASH : ORIGIN = 0x00000000, LENGTH = 4M
    RAM : ORIGIN = 0x20000000, LENGTH = 4M
}
