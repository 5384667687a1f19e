/* A stand-in for TinyUSB's tusb.h, for building the kit's TinyUSB glue (firmware/src/tinyusb_vendor.c)
 * on the host: the types, constants and functions the glue uses, as TinyUSB documents them
 * (src/common/tusb_types.h, src/device/usbd.h, src/class/vendor/vendor_device.h), written here;
 * tests/test_tinyusb_glue.cpp implements the functions the way TinyUSB's device stack behaves. */
#ifndef CALBENCH_FAKE_TUSB_H
#define CALBENCH_FAKE_TUSB_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum { TUSB_DIR_OUT = 0, TUSB_DIR_IN = 1 };
enum { TUSB_REQ_TYPE_STANDARD = 0, TUSB_REQ_TYPE_CLASS = 1, TUSB_REQ_TYPE_VENDOR = 2 };
enum { TUSB_REQ_RCPT_DEVICE = 0, TUSB_REQ_RCPT_INTERFACE = 1, TUSB_REQ_RCPT_ENDPOINT = 2 };
enum { CONTROL_STAGE_IDLE = 0, CONTROL_STAGE_SETUP = 1, CONTROL_STAGE_DATA = 2, CONTROL_STAGE_ACK = 3 };

/* The setup packet; bmRequestType's bits as a little-endian target lays them out. */
typedef struct {
  union {
    struct {
      uint8_t recipient : 5;
      uint8_t type : 2;
      uint8_t direction : 1;
    } bmRequestType_bit;
    uint8_t bmRequestType;
  };
  uint8_t bRequest;
  uint16_t wValue;
  uint16_t wIndex;
  uint16_t wLength;
} tusb_control_request_t;

bool tud_control_xfer(uint8_t rhport, tusb_control_request_t const* request, void* buffer, uint16_t len);
bool tud_control_status(uint8_t rhport, tusb_control_request_t const* request);
uint32_t tud_vendor_write_available(void);
uint32_t tud_vendor_write(const void* buffer, uint32_t bufsize);
uint32_t tud_vendor_write_flush(void);
bool tud_vendor_control_xfer_cb(uint8_t rhport, uint8_t stage, tusb_control_request_t const* request);

#ifdef __cplusplus
}
#endif

#endif
