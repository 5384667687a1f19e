/* Little-endian stores, the kit's one byte order on the wire (docs/node-protocol.md). Private to the
 * kit's sources. */
#ifndef CALBENCH_BYTES_H
#define CALBENCH_BYTES_H

#include <stdint.h>

static inline void put_u16(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)(v & 0xFFu);
  p[1] = (uint8_t)(v >> 8);
}

static inline void put_u32(uint8_t* p, uint32_t v) {
  p[0] = (uint8_t)(v & 0xFFu);
  p[1] = (uint8_t)((v >> 8) & 0xFFu);
  p[2] = (uint8_t)((v >> 16) & 0xFFu);
  p[3] = (uint8_t)(v >> 24);
}

#endif /* CALBENCH_BYTES_H */
