/* A generic Cortex-M4F: 1 MiB of flash and 192 KiB of contiguous SRAM (an
 * STM32F427/429-class part; QEMU's netduinoplus2 maps the same). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 192K
}

/* Reserved for the stack above the statics; the link fails when the
 * statics leave less. */
_stack_size = 32K;
