// Host -> board servo frames for the PCA9685 sketch: the same framing as the input protocol
// (docs/protocols.md), [u8 version=1][u8 seq][u8 count][count x (u8 channel, u16 LE quarter-microseconds)]
// [u16 LE CRC-16/CCITT-FALSE of the bytes before it], COBS-encoded, then 0x00.
// Pure C, no Arduino calls, so the host tests build it with cc (tests/test_pca9685.py).
#ifndef SERVO_PROTOCOL_H
#define SERVO_PROTOCOL_H
#include <stddef.h>
#include <stdint.h>

#define SERVO_CHANNELS 16
#define SERVO_MIN_QUS (500 * 4)    // the board's own hard limits, whatever the host sends
#define SERVO_MAX_QUS (2500 * 4)
#define SERVO_MAX_FRAME (3 + 3 * SERVO_CHANNELS + 2)

typedef struct {
  uint8_t buf[SERVO_MAX_FRAME + 8];   // COBS bytes of the frame being received
  size_t len;
  uint8_t overflow;                   // the frame grew too long: skip to the next 0x00
  uint16_t target_qus[SERVO_CHANNELS];// 0: never commanded (no pulses)
  uint32_t frames, bad_frames, clamped;
  int last_seq;
} servo_rx;

uint16_t servo_crc16(const uint8_t *data, size_t len);
size_t servo_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t out_size);  // 0 on error
void servo_rx_init(servo_rx *rx);
// Feed one byte from the serial port; returns 1 when a valid frame was applied.
int servo_rx_byte(servo_rx *rx, uint8_t byte);
// PCA9685 counts (of 4096 per 20 ms at 50 Hz) for a pulse of `qus` quarter-microseconds.
uint16_t servo_qus_to_ticks(uint16_t qus);
#endif
