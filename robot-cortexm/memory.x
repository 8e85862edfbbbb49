/* Modelled part: STM32F051x8 (Cortex-M0, 48 MHz max, 8 MHz HSI at reset), the class of
   small Cortex-M0 MCUs newer swarm robots use: 64 KB flash, 8 KB SRAM. Another part needs
   only these two lines changed (and the board notes in src/lib.rs). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 64K
  RAM   : ORIGIN = 0x20000000, LENGTH = 8K
}
