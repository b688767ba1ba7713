/* A generic Cortex-M4F: the architecture's code region at 0 (where parts
 * map or alias their flash) and SRAM at 0x20000000; 1 MiB of flash and
 * 320 KiB of contiguous SRAM (an STM32F469-class part). QEMU's mps2-an386,
 * a Cortex-M4F board, maps both. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 320K
}

/* Reserved for the stack above the statics; the link fails when the
 * statics leave less. */
_stack_size = 32K;
