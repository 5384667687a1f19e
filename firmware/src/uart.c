/* The UART transport: commands in, replies and frames out (calbench/uart.h). */
#include "calbench/uart.h"

#include <string.h>

void calbench_uart_init(calbench_uart_t* uart, calbench_node_t* node) {
  memset(uart, 0, sizeof *uart);
  uart->node = node;
}

static void reply(calbench_uart_t* uart, uint8_t request, int result, const uint8_t* data) {
  uint8_t* r = uart->reply;
  const uint8_t len = (uint8_t)(result > 0 ? result : 0);
  uint16_t crc;
  r[0] = CALBENCH_SYNC0;
  r[1] = CALBENCH_REPLY_SYNC1;
  r[2] = request;
  r[3] = (uint8_t)(result == CALBENCH_STALL ? 1u : 0u);
  r[4] = len;
  if (len) memcpy(r + 5, data, len);
  crc = calbench_crc16(r + 2, 3u + len);
  r[5 + len] = (uint8_t)(crc & 0xFFu);
  r[6 + len] = (uint8_t)(crc >> 8);
  uart->reply_len = (uint8_t)(7u + len);
  uart->reply_at = 0;
}

static void run(calbench_uart_t* uart, uint8_t request, uint16_t value, uint8_t* data, uint16_t length) {
  const int result = calbench_node_control(uart->node, request, value, data, length);
  reply(uart, request, result, data);
}

/* How many argument bytes follow a command, as far as those in already tell (-1: not a command). */
static int arguments(const calbench_uart_t* uart) {
  switch (uart->command) {
    case 'S':
    case 'K':
    case 'B':
      return 2;
    case 'R':
      return 3;
    case 'W':
      return uart->have < 3u ? 3 : 3 + uart->args[2] + 2;
    default:
      return 0;
  }
}

static uint16_t arg16(const calbench_uart_t* uart) {
  return (uint16_t)(uart->args[0] | (uint16_t)(uart->args[1] << 8));
}

/* The command whole: run it. */
static void execute(calbench_uart_t* uart) {
  uint8_t data[CALBENCH_IDENTITY_SIZE];
  const uint8_t command = uart->command;
  uart->command = 0;
  switch (command) {
    case 'I':
      run(uart, CALBENCH_GET_IDENTITY, 0, data, (uint16_t)sizeof data);
      break;
    case 'S':
      run(uart, CALBENCH_START, arg16(uart), data, 0);
      break;
    case 'K':
      run(uart, CALBENCH_START_CALIBRATED, arg16(uart), data, 0);
      break;
    case 'P':
      run(uart, CALBENCH_STOP, 0, data, 0);
      break;
    case 'C':
      run(uart, CALBENCH_GET_CLOCK, 0, data, (uint16_t)sizeof data);
      break;
    case 'B':
      run(uart, CALBENCH_CAL_BEGIN, arg16(uart), data, 0);
      break;
    case 'W':
      run(uart, CALBENCH_CAL_WRITE, arg16(uart), uart->args + 3, (uint16_t)(uart->args[2] + 2u));
      break;
    case 'M':
      run(uart, CALBENCH_CAL_COMMIT, 0, data, 0);
      break;
    case 'R':
      run(uart, CALBENCH_CAL_READ, arg16(uart), data,
          uart->args[2] < sizeof data ? uart->args[2] : (uint16_t)sizeof data);
      break;
    case 'T':
      run(uart, CALBENCH_CAL_STATUS, 0, data, (uint16_t)sizeof data);
      break;
    default:
      reply(uart, command, CALBENCH_STALL, 0);
      break;
  }
}

void calbench_uart_receive(calbench_uart_t* uart, uint8_t byte) {
  if (uart->command) {
    uart->args[uart->have++] = byte;
    /* A chunk longer than the kit takes is refused whole when its bytes are in (the host waits for the
     * reply), so the command channel keeps its footing. */
    if (uart->command == 'W' && uart->have == 3u && (byte == 0u || byte > CALBENCH_CAL_CHUNK_MAX)) {
      uart->command = 0;
      reply(uart, CALBENCH_CAL_WRITE, CALBENCH_STALL, 0);
      return;
    }
    if ((int)uart->have == arguments(uart)) execute(uart);
    return;
  }
  uart->command = byte;
  uart->have = 0;
  if (arguments(uart) == 0) execute(uart);
}

size_t calbench_uart_transmit(calbench_uart_t* uart, uint8_t* out, size_t max) {
  size_t n = 0;
  /* A reply goes out whole, and only where a frame ends (a frame split by the last call first). */
  if (uart->reply_len && uart->reply_at == 0 && uart->node->out_at != uart->node->out_len) {
    const size_t rest = (size_t)(uart->node->out_len - uart->node->out_at);
    n = calbench_node_read(uart->node, out, rest < max ? rest : max);
    if (uart->node->out_at != uart->node->out_len) return n;
  }
  if (uart->reply_len) {
    size_t take = (size_t)(uart->reply_len - uart->reply_at);
    if (take > max - n) take = max - n;
    memcpy(out + n, uart->reply + uart->reply_at, take);
    n += take;
    uart->reply_at = (uint8_t)(uart->reply_at + take);
    if (uart->reply_at == uart->reply_len) uart->reply_len = uart->reply_at = 0;
    if (uart->reply_len) return n;
  }
  return n + calbench_node_read(uart->node, out + n, max - n);
}
