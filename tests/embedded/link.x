/* Minimal Cortex-M linker script: vector table, code and constants in
 * flash, initialised data copied to RAM by Reset, zeroed .bss, the stack at
 * the top of RAM. */
INCLUDE memory.x

ENTRY(Reset);
EXTERN(__VECTORS);

SECTIONS
{
  .vector_table ORIGIN(FLASH) :
  {
    LONG(ORIGIN(RAM) + LENGTH(RAM));
    KEEP(*(.vector_table));
  } > FLASH

  .text : { *(.text .text.*); } > FLASH

  .rodata : ALIGN(4) { *(.rodata .rodata.*); . = ALIGN(4); } > FLASH

  .data : ALIGN(8)
  {
    __sdata = .;
    *(.data .data.*);
    . = ALIGN(4);
    __edata = .;
  } > RAM AT > FLASH
  __sidata = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(8)
  {
    __sbss = .;
    *(.bss .bss.*);
    *(COMMON);
    . = ALIGN(4);
    __ebss = .;
  } > RAM

  /DISCARD/ : { *(.ARM.exidx .ARM.exidx.* .ARM.extab.*); }
}

ASSERT(__ebss + _stack_size <= ORIGIN(RAM) + LENGTH(RAM),
       "statics leave less than _stack_size of RAM for the stack");
