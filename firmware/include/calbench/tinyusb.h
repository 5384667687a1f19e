/*
 * calbench node kit: the USB transport on TinyUSB's vendor class (https://github.com/hathach/tinyusb,
 * src/class/vendor/vendor_device.h). The firmware's TinyUSB configuration has one vendor interface
 * (CFG_TUD_VENDOR 1, interface 0, class 0xFF) with a bulk IN endpoint 0x81 (docs/node-protocol.md),
 * buffered (CFG_TUD_VENDOR_TX_BUFSIZE > 0), and its descriptors give the node's serial as iSerial.
 *
 *   calbench_tinyusb_init(&node)      once, after calbench_node_init()
 *   calbench_tinyusb_task()           in the main loop, after tud_task(): the ring into the bulk IN FIFO
 *   tud_vendor_control_xfer_cb()      defined here: calbench's vendor requests to calbench_node_control()
 *
 * A firmware with vendor requests of its own defines CALBENCH_TINYUSB_OWN_CALLBACK, writes its own
 * tud_vendor_control_xfer_cb() and calls calbench_tinyusb_control_xfer() for the requests to
 * interface 0 it does not answer itself.
 *
 * Built only where TinyUSB is (it is not a Debian package): the tests build it against a stand-in
 * tusb.h that does what TinyUSB documents (tests/fake_tinyusb/), not against TinyUSB itself.
 */
#ifndef CALBENCH_TINYUSB_H
#define CALBENCH_TINYUSB_H

#include "calbench/node.h"
#include "tusb.h"

#ifdef __cplusplus
extern "C" {
#endif

void calbench_tinyusb_init(calbench_node_t* node);
void calbench_tinyusb_task(void);
bool calbench_tinyusb_control_xfer(uint8_t rhport, uint8_t stage, tusb_control_request_t const* request);

#ifdef __cplusplus
}
#endif

#endif /* CALBENCH_TINYUSB_H */
