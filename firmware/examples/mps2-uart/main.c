/*
 * A complete node on a Cortex-M board with a UART: Arm's MPS2 (AN386, Cortex-M4), which QEMU
 * emulates (`qemu-system-arm -M mps2-an386`). The node kit (calbench/node.h, calbench/uart.h)
 * over the board's CMSDK UART0, sampled by SysTick at the rate START asks for.
 *
 * It has no IMU: each sample's counts are a function of its sequence number (sample_counts below),
 * so a host can check every count it receives. A real node reads its sensor in sample_isr instead.
 */
#include <stdint.h>
#include <string.h>

#include "calbench/node.h"
#include "calbench/uart.h"

#define CPU_HZ 25000000u /* the MPS2's 25 MHz */

/* CMSDK APB UART0 (the board's first serial port). */
#define UART0_DATA (*(volatile uint32_t*)0x40004000u)
#define UART0_STATE (*(volatile uint32_t*)0x40004004u) /* bit 0 TX full, bit 1 RX full */
#define UART0_CTRL (*(volatile uint32_t*)0x40004008u)  /* bit 0 TX enable, bit 1 RX enable */
#define UART0_BAUDDIV (*(volatile uint32_t*)0x40004010u)

/* SysTick (the Cortex-M core's timer). */
#define SYST_CSR (*(volatile uint32_t*)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t*)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t*)0xE000E018u)

static const calbench_identity_t identity = {12,
                                             {410.0f, 410.0f, 410.0f},
                                             {2048.0f, 2048.0f, 2048.0f},
                                             {16.4f, 16.4f, 16.4f},
                                             {2048.0f, 2048.0f, 2048.0f},
                                             "kit-mps2",
                                             CALBENCH_KIT_VERSION_STRING};
static calbench_sample_t ring[64];
static calbench_node_t node;
static calbench_uart_t uart;

/* The µs clock: SysTick periods elapsed, and the part of the current one (a 1 ms period when idle). */
static volatile uint32_t period_us = 1000, elapsed_us = 0;
static volatile uint32_t samples = 0;

static uint32_t clock_us(void* user) {
  uint32_t before, cvr, after;
  (void)user;
  do {
    before = elapsed_us;
    cvr = SYST_CVR;
    after = elapsed_us;
  } while (before != after);
  return before + (SYST_RVR - cvr) / (CPU_HZ / 1000000u);
}

static void systick_at(uint32_t hz) {
  SYST_CSR = 0;
  period_us = 1000000u / hz;
  SYST_RVR = CPU_HZ / hz - 1u;
  SYST_CVR = 0;
  SYST_CSR = 7; /* the CPU clock, the interrupt, enabled */
}

static int start(void* user, uint16_t hz) {
  (void)user;
  if (hz > 2000u) return 1; /* this board's UART at 115200 carries ~460 frames a second; leave headroom */
  samples = 0;
  systick_at(hz);
  return 0;
}

static void stop(void* user) {
  (void)user;
  systick_at(1000); /* back to the idle clock */
}

/* The calibration's storage. This board has no flash the program may write, so it is RAM that
 * keeps its contents over a soft reset: a real node erases and writes its flash page (or EEPROM)
 * here, and returns non-zero when that fails. */
static uint8_t stored[CALBENCH_CALIBRATION_MAX];
static uint16_t stored_length;

static int store_calibration(void* user, const uint8_t* record, uint16_t length) {
  (void)user;
  memcpy(stored, record, length);
  stored_length = length;
  return 0;
}

/* The example's known counts: sample n's, as the host test recomputes them. */
static void sample_counts(uint32_t n, int16_t c[6]) {
  int i;
  for (i = 0; i < 6; ++i) c[i] = (int16_t)((int32_t)((n * 37u + (uint32_t)i * 1000u) % 4096u) - 2048);
}

void SysTick_Handler(void) {
  /* The timestamp first: the sample's instant. */
  const uint32_t t = elapsed_us + period_us;
  elapsed_us = t;
  if (node.streaming) {
    int16_t c[6];
    sample_counts(samples++, c);
    (void)calbench_node_push(&node, t, c, 2500);
  }
}

int main(void) {
  const calbench_node_config_t config = {&identity, clock_us, start, stop, 0, ring, 64, store_calibration};
  UART0_BAUDDIV = CPU_HZ / 115200u;
  UART0_CTRL = 3;
  calbench_node_init(&node, &config);
  /* What the storage kept, if it holds a record (a blank page does not pass the check). */
  if (stored_length) (void)calbench_node_load_calibration(&node, stored, sizeof stored);
  calbench_uart_init(&uart, &node);
  systick_at(1000);
  for (;;) {
    uint8_t out[1];
    if (UART0_STATE & 2u) calbench_uart_receive(&uart, (uint8_t)UART0_DATA);
    if (!(UART0_STATE & 1u) && calbench_uart_transmit(&uart, out, 1)) UART0_DATA = out[0];
  }
}
