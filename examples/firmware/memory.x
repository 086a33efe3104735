/* QEMU's mps2-an386 (Arm MPS2 board, AN386 image: a Cortex-M4 with FPU), as QEMU 7.2 maps it
   (hw/arm/mps2.c): ZBT SSRAM1 at 0x0000_0000 (4 MiB, where the vector table and the code go;
   "flash" here, it is what a real part would flash) and ZBT SSRAM2/3 at 0x2000_0000 (4 MiB). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
