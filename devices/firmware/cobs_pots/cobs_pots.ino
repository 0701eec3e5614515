// Six potentiometers on A0-A5 -> COBS-framed binary packets with a sequence number and CRC-16.
// Frame (docs/protocols.md): [u8 version=1][u8 seq][u8 count][count x (u8 channel, u16 LE value)]
//                            [u16 LE CRC-16/CCITT-FALSE of all the bytes before it], COBS-encoded, then 0x00.
// fas-control: serial:/dev/ttyACM0?protocol=cobs&baud=1000000
const uint8_t N = 6;
uint8_t seq = 0;

uint16_t crc16_ccitt_false(const uint8_t *data, size_t len) {
  uint16_t crc = 0xFFFF;                       // init 0xFFFF, poly 0x1021, no reflection, no final xor
  while (len--) {
    crc ^= (uint16_t)(*data++) << 8;
    for (uint8_t b = 0; b < 8; b++) crc = (crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1;
  }
  return crc;
}

// COBS: replace every 0x00 by the distance to the next one; out needs len + len/254 + 1 bytes.
size_t cobs_encode(const uint8_t *in, size_t len, uint8_t *out) {
  size_t code_at = 0, o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < len; i++) {
    if (in[i] == 0) { out[code_at] = code; code_at = o++; code = 1; continue; }
    out[o++] = in[i];
    if (++code == 0xFF) { out[code_at] = code; code_at = o++; code = 1; }
  }
  out[code_at] = code;
  return o;
}

void setup() {
  Serial.begin(1000000);
  Serial.write((uint8_t)0);                    // a delimiter first: the reader resynchronises on it
}

void loop() {
  uint8_t frame[3 + 3 * N + 2], wire[sizeof(frame) + 2];
  size_t n = 0;
  frame[n++] = 1; frame[n++] = seq++; frame[n++] = N;
  for (uint8_t ch = 0; ch < N; ch++) {
    uint16_t v = analogRead(A0 + ch);
    frame[n++] = ch; frame[n++] = v & 0xFF; frame[n++] = v >> 8;
  }
  uint16_t crc = crc16_ccitt_false(frame, n);
  frame[n++] = crc & 0xFF; frame[n++] = crc >> 8;
  Serial.write(wire, cobs_encode(frame, n, wire));
  Serial.write((uint8_t)0);
  delayMicroseconds(1000);                     // ~1000 frames a second
}
