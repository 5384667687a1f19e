/*
 * calbench node kit: the firmware side of calbench's node protocol
 * (docs/node-protocol.md, docs/firmware.md), in C99 for microcontrollers.
 *
 * No dynamic memory, nothing of libc beyond <stdint.h>, <stddef.h> and
 * <string.h>, no RTOS. One node is one calbench_node_t the firmware owns:
 *
 *   sampling interrupt --calbench_node_push()--> ring of frames --calbench_node_read()--> transport
 *   transport's control request --calbench_node_control()--> identity, start, stop, clock
 *
 * calbench_node_push() is the one function meant for an interrupt: it is the
 * ring's only producer; calbench_node_read() its only consumer (the main loop
 * or the transport's callback). Between them only the ring's head and tail
 * indices are shared, each written by one side (a lock-free single-producer
 * single-consumer ring: no interrupt is masked). Every other function runs in
 * the main loop.
 *
 * A raw stream frame is 25 bytes (little-endian):
 *   0xA5 0x5A | len = 20 | seq u16 | t u32 (µs) | ax ay az gx gy gz i16 | temp i16 (0.01 °C) | crc u16
 * a calibrated one (START_CALIBRATED) 49, the counts and what the node's calibration makes of them:
 *   0xA5 0x5A | len = 44 | seq u16 | t u32 | counts i16 x6 | ax ay az (g) gx gy gz (°/s) f32 x6 | temp i16 | crc u16
 *   crc = CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over len and the payload.
 * The sequence number counts samples, dropped ones too: a full ring drops the
 * new sample, counts it, and the host sees the gap. The ring holds samples, not
 * frames: the frame (its CRC, and the calibration's floating point) is made by
 * calbench_node_read() in the main loop, never in the interrupt.
 *
 * The calibration the node holds (calbench/calibration.h) is written by the
 * host in chunks (CAL_BEGIN, CAL_WRITE..., CAL_COMMIT), handed to the
 * firmware's store callback once whole and checked, read back by CAL_READ,
 * and named in the identity block by the checksum of the file it came from.
 */
#ifndef CALBENCH_NODE_H
#define CALBENCH_NODE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define CALBENCH_KIT_VERSION_MAJOR 1
#define CALBENCH_KIT_VERSION_MINOR 1
#define CALBENCH_KIT_VERSION_STRING "1.1"

/* The CRC from a 512-byte table (fast) or bitwise (no table): define CALBENCH_CRC_TABLE to 1 or 0. */
#ifndef CALBENCH_CRC_TABLE
#define CALBENCH_CRC_TABLE 1
#endif

/* A compiler barrier between writing a frame and publishing it (the ring's head). On a single-core
 * Cortex-M with the ring in plain RAM it is enough; a multi-core part defines it as __DMB(). */
#ifndef CALBENCH_BARRIER
#if defined(__GNUC__) || defined(__clang__)
#define CALBENCH_BARRIER() __asm__ volatile("" ::: "memory")
#else
#define CALBENCH_BARRIER() ((void)0)
#endif
#endif

#define CALBENCH_FRAME_SIZE 25u
#define CALBENCH_PAYLOAD_LENGTH 20u
#define CALBENCH_CALIBRATED_FRAME_SIZE 49u
#define CALBENCH_CALIBRATED_PAYLOAD_LENGTH 44u
/* Identity block version 2: version 1's 82 bytes, then the kit's version (major, minor: where every
 * later version keeps it, so an older host can name it), the capabilities, and the checksum of the
 * calibration the node applies (zeros: none). */
#define CALBENCH_IDENTITY_VERSION 2u
#define CALBENCH_IDENTITY_SIZE 118u
#define CALBENCH_CAP_CALIBRATION 0x0001u       /* CAL_BEGIN, CAL_WRITE, CAL_COMMIT, CAL_READ, CAL_STATUS */
#define CALBENCH_CAP_CALIBRATED_STREAM 0x0002u /* START_CALIBRATED */
#define CALBENCH_SYNC0 0xA5u
#define CALBENCH_SYNC1 0x5Au

/* Control requests (USB: vendor, recipient interface; the UART's commands map onto them). */
enum calbench_request {
  CALBENCH_GET_IDENTITY = 0x01, /* IN: the identity block */
  CALBENCH_START = 0x02,        /* OUT: wValue = sample rate, Hz (1-10000) */
  CALBENCH_STOP = 0x03,         /* OUT */
  CALBENCH_GET_CLOCK = 0x04,    /* IN: u32, the node clock in µs */
  /* Identity version 2, capability CALBENCH_CAP_CALIBRATION: */
  CALBENCH_CAL_BEGIN = 0x05,  /* OUT: wValue = the record's length; the held calibration is dropped */
  CALBENCH_CAL_WRITE = 0x06,  /* OUT: wValue = offset; data = 1-64 bytes of the record, then their crc u16 */
  CALBENCH_CAL_COMMIT = 0x07, /* OUT: the record checked, stored (the store callback), applied */
  CALBENCH_CAL_READ = 0x08,   /* IN: wValue = offset; up to wLength bytes of the held record */
  CALBENCH_CAL_STATUS = 0x09, /* IN: u8 the last calibration request's result (calbench_cal_result), u16 length held */
  /* Capability CALBENCH_CAP_CALIBRATED_STREAM: */
  CALBENCH_START_CALIBRATED = 0x0A /* OUT: wValue = rate, Hz; calibrated frames (STALL without a calibration) */
};

/* What the last calibration request did (CAL_STATUS); a STALL of CAL_* leaves its reason here. */
enum calbench_cal_result {
  CALBENCH_CAL_OK = 0,
  CALBENCH_CAL_TOO_LONG = 1,       /* CAL_BEGIN's length is more than CALBENCH_CALIBRATION_MAX or less than a header */
  CALBENCH_CAL_OUT_OF_ORDER = 2,   /* a chunk not at the next offset, past the length, or without CAL_BEGIN */
  CALBENCH_CAL_CHUNK_CRC = 3,      /* a chunk's crc is wrong */
  CALBENCH_CAL_INCOMPLETE = 4,     /* CAL_COMMIT before the whole record arrived */
  CALBENCH_CAL_RECORD_CRC = 5,     /* the record's own crc is wrong */
  CALBENCH_CAL_RECORD_VERSION = 6, /* a record version (or magic) this kit does not read */
  CALBENCH_CAL_MALFORMED = 7,      /* a length, a model kind, knots, or a parameter that is not finite */
  CALBENCH_CAL_STORE_FAILED = 8,   /* the store callback refused it */
  CALBENCH_CAL_NONE = 9            /* nothing held (CAL_READ, START_CALIBRATED) */
};
/* calbench_node_control()'s answer to a request it does not know or cannot do. */
#define CALBENCH_STALL (-1)

typedef struct calbench_identity {
  uint8_t adc_bits;           /* 8-16 */
  float accel_sensitivity[3]; /* datasheet, counts per g */
  float accel_offset[3];      /* datasheet, counts */
  float gyro_sensitivity[3];  /* counts per °/s */
  float gyro_offset[3];       /* counts */
  char model[16];             /* ASCII, NUL-padded (not necessarily terminated) */
  char firmware[16];
} calbench_identity_t;

/* One sample in the ring: its payload bytes as a raw frame carries them (seq, t, counts, temp). */
typedef struct calbench_sample {
  uint8_t bytes[CALBENCH_PAYLOAD_LENGTH];
} calbench_sample_t;

/* The largest calibration record the node holds (calbench/calibration.h: two matrix or piecewise
 * models with thermal terms, CALBENCH_MAX_KNOTS knots an axis). */
#ifndef CALBENCH_MAX_KNOTS
#define CALBENCH_MAX_KNOTS 5
#endif
#define CALBENCH_CAL_HEADER_SIZE 80u
#define CALBENCH_CAL_CHUNK_MAX 64u /* record bytes a CAL_WRITE carries at most */
#define CALBENCH_CAL_SENSOR_MAX (5u + 4u * ((6u * CALBENCH_MAX_KNOTS > 21u ? 6u * CALBENCH_MAX_KNOTS : 21u) + 24u))
#define CALBENCH_CALIBRATION_MAX (CALBENCH_CAL_HEADER_SIZE + 2u * CALBENCH_CAL_SENSOR_MAX + 2u)

typedef struct calbench_node_config {
  const calbench_identity_t* identity;
  /* The node clock in µs (a free-running timer): the frames' timestamps come from the caller of
   * calbench_node_push(), GET_CLOCK from this. */
  uint32_t (*clock_us)(void* user);
  /* Start sampling at rate_hz (0: the node cannot, the request STALLs); stop sampling. */
  int (*start)(void* user, uint16_t rate_hz);
  void (*stop)(void* user);
  void* user;
  /* The ring: ring_frames samples (a power of two, 2-32768), the firmware's own. */
  calbench_sample_t* ring;
  uint16_t ring_frames;
  /* Keeps a calibration record (the node's flash or EEPROM): 0 stored, else refused. Called from
   * calbench_node_control() (CAL_COMMIT) with the whole record, checked. At power-up the firmware hands
   * what it stored to calbench_node_load_calibration(). Null: the node holds a calibration until reset. */
  int (*store_calibration)(void* user, const uint8_t* record, uint16_t length);
} calbench_node_config_t;

typedef struct calbench_node {
  calbench_node_config_t config;
  volatile uint16_t head;     /* written by push (the producer) only */
  volatile uint16_t tail;     /* written by read (the consumer) only */
  volatile uint16_t sequence; /* the next sample's */
  volatile uint32_t dropped;  /* samples the full ring refused, since START */
  volatile uint8_t streaming;
  uint8_t calibrated_stream;                     /* frames carry calibrated values (START_CALIBRATED) */
  uint8_t out[CALBENCH_CALIBRATED_FRAME_SIZE];   /* the frame read is handing out */
  uint8_t out_len, out_at;                       /* its size, and what of it is out */
  uint8_t cal_result;                            /* calbench_cal_result of the last CAL_ request */
  uint16_t cal_length;                           /* the held record's (0: none) */
  uint16_t cal_expected, cal_have;               /* a write under way: the length, the bytes in */
  uint16_t cal_sensor[2];                        /* where the accelerometer's and gyroscope's models start */
  uint8_t calibration[CALBENCH_CALIBRATION_MAX]; /* the held record, or the one being written */
} calbench_node_t;

/* 0 on success; -1 when the configuration is unusable (no identity or clock, a ring size that is not
 * a power of two). */
int calbench_node_init(calbench_node_t* node, const calbench_node_config_t* config);

/* ISR-safe (the ring's only producer). One sample: 0 queued, 1 dropped (ring full: counted, its
 * sequence number skipped), -1 not streaming (nothing happens). */
int calbench_node_push(calbench_node_t* node, uint32_t t_us, const int16_t counts[6], int16_t temp_centi_c);

/* The ring's only consumer: up to max bytes of queued frames into out (a frame may be split between
 * calls); the number of bytes. */
size_t calbench_node_read(calbench_node_t* node, uint8_t* out, size_t max);
/* Samples waiting (each one frame). */
uint16_t calbench_node_pending(const calbench_node_t* node);

/* A control request, as USB's setup packet gives it: IN requests write their data into data (at most
 * length bytes: wLength) and return how many; OUT requests read length bytes of data (what the host
 * sent) and return 0; CALBENCH_STALL for what the node does not know or cannot do. */
int calbench_node_control(calbench_node_t* node, uint8_t request, uint16_t value, uint8_t* data, uint16_t length);

/* At power-up, what the store callback kept (available bytes of it: a whole storage page will do, the
 * record says its own length): checked as CAL_COMMIT checks it, then applied. A calbench_cal_result
 * (CALBENCH_CAL_OK: held; an erased page fails the record's CRC or length). */
int calbench_node_load_calibration(calbench_node_t* node, const uint8_t* record, uint16_t available);

/* The pure parts, for tests and for transports. */
uint16_t calbench_crc16(const uint8_t* bytes, size_t n);
void calbench_encode_frame(uint8_t out[CALBENCH_FRAME_SIZE], uint16_t seq, uint32_t t_us, const int16_t counts[6],
                           int16_t temp_centi_c);
/* checksum: the held calibration's (32 bytes), or null for none. */
void calbench_encode_identity(uint8_t out[CALBENCH_IDENTITY_SIZE], const calbench_identity_t* id,
                              const uint8_t* checksum);

#ifdef __cplusplus
}
#endif

#endif /* CALBENCH_NODE_H */
