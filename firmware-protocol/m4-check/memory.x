/* A typical Cortex-M4F part (STM32F4-class): 512 KiB flash, 128 KiB RAM. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
