#include "servo_protocol.h"

uint16_t servo_crc16(const uint8_t *data, size_t len) {
  uint16_t crc = 0xFFFF;  // CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor
  while (len--) {
    crc ^= (uint16_t)(*data++) << 8;
    for (uint8_t b = 0; b < 8; b++) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  }
  return crc;
}

size_t servo_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t out_size) {
  size_t i = 0, o = 0;
  while (i < len) {
    uint8_t code = in[i++];
    if (code == 0) return 0;
    for (uint8_t k = 1; k < code; k++) {
      if (i >= len || in[i] == 0 || o >= out_size) return 0;
      out[o++] = in[i++];
    }
    if (code != 0xFF && i < len) {
      if (o >= out_size) return 0;
      out[o++] = 0;
    }
  }
  return o;
}

void servo_rx_init(servo_rx *rx) {
  rx->len = 0;
  rx->overflow = 0;
  rx->frames = rx->bad_frames = rx->clamped = 0;
  rx->last_seq = -1;
  for (int i = 0; i < SERVO_CHANNELS; i++) rx->target_qus[i] = 0;
}

static int apply_frame(servo_rx *rx, const uint8_t *f, size_t n) {
  if (n < 5 || f[0] != 1) return 0;
  size_t count = f[2];
  if (count > SERVO_CHANNELS || n != 3 + 3 * count + 2) return 0;
  uint16_t crc = (uint16_t)(f[n - 2] | (f[n - 1] << 8));
  if (servo_crc16(f, n - 2) != crc) return 0;
  for (size_t i = 0; i < count; i++) {  // check every channel before moving any
    if (f[3 + 3 * i] >= SERVO_CHANNELS) return 0;
  }
  for (size_t i = 0; i < count; i++) {
    uint8_t ch = f[3 + 3 * i];
    uint16_t qus = (uint16_t)(f[4 + 3 * i] | (f[5 + 3 * i] << 8));
    if (qus < SERVO_MIN_QUS) { qus = SERVO_MIN_QUS; rx->clamped++; }
    if (qus > SERVO_MAX_QUS) { qus = SERVO_MAX_QUS; rx->clamped++; }
    rx->target_qus[ch] = qus;
  }
  rx->last_seq = f[1];
  return 1;
}

int servo_rx_byte(servo_rx *rx, uint8_t byte) {
  if (byte != 0) {
    if (rx->len < sizeof(rx->buf)) rx->buf[rx->len++] = byte;
    else rx->overflow = 1;
    return 0;
  }
  int ok = 0;
  if (rx->len > 0) {
    uint8_t frame[SERVO_MAX_FRAME + 8];
    size_t n = rx->overflow ? 0 : servo_cobs_decode(rx->buf, rx->len, frame, sizeof(frame));
    ok = n ? apply_frame(rx, frame, n) : 0;
    if (ok) rx->frames++; else rx->bad_frames++;
  }
  rx->len = 0;
  rx->overflow = 0;
  return ok;
}

uint16_t servo_qus_to_ticks(uint16_t qus) {
  return (uint16_t)(((uint32_t)qus * 4096u + 40000u) / 80000u);  // 20 000 us = 80 000 quarter-us per cycle
}
