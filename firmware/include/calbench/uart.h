/*
 * calbench node kit: the UART transport (docs/node-protocol.md, "Over a serial line").
 *
 * The same stream frames as over USB, and a one-byte command channel for
 * what USB's control requests do (arguments little-endian):
 *
 *   host -> node:  'I'            GET_IDENTITY
 *                  'S' rate u16   START at rate Hz
 *                  'P'            STOP
 *                  'C'            GET_CLOCK
 *                  'K' rate u16   START_CALIBRATED
 *                  'B' len u16    CAL_BEGIN
 *                  'W' offset u16, n u8 (1-64), n bytes, crc u16 of them   CAL_WRITE
 *                  'M'            CAL_COMMIT
 *                  'R' offset u16, n u8   CAL_READ (n bytes at most)
 *                  'T'            CAL_STATUS
 *   node -> host:  a reply, between two stream frames (never inside one):
 *                  0xA5 0x5B | request u8 | status u8 (0 done, 1 stall) | len u8 | data | crc u16
 *                  crc = CRC-16/CCITT-FALSE over request, status, len and data.
 *
 * An unknown command byte is answered with a stall naming it (request = the byte).
 * calbench_uart_receive() and calbench_uart_transmit() run in the main loop: the
 * first may call the node's start and stop callbacks. The sampling interrupt
 * only pushes (calbench/node.h).
 */
#ifndef CALBENCH_UART_H
#define CALBENCH_UART_H

#include "calbench/node.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CALBENCH_REPLY_SYNC1 0x5Bu
#define CALBENCH_REPLY_MAX (5u + CALBENCH_IDENTITY_SIZE + 2u)

typedef struct calbench_uart {
  calbench_node_t* node;
  uint8_t command; /* a command waiting for its argument bytes (0: none) */
  uint8_t args[3u + CALBENCH_CAL_CHUNK_MAX + 2u];
  uint8_t have;
  uint8_t reply[CALBENCH_REPLY_MAX];
  uint8_t reply_len, reply_at;
} calbench_uart_t;

void calbench_uart_init(calbench_uart_t* uart, calbench_node_t* node);
/* A byte from the host (the RX FIFO, read in the main loop). */
void calbench_uart_receive(calbench_uart_t* uart, uint8_t byte);
/* Up to max bytes to send now (a reply first, at a frame boundary, then stream frames); how many. */
size_t calbench_uart_transmit(calbench_uart_t* uart, uint8_t* out, size_t max);

#ifdef __cplusplus
}
#endif

#endif /* CALBENCH_UART_H */
