/* A generic Cortex-M4F: 1 MiB of flash, 128 KiB of SRAM (an STM32F405-class
 * part). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}

/* Reserved for the stack above the statics; the link fails when the
 * statics leave less. */
_stack_size = 32K;
