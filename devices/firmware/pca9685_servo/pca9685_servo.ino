// Up to 16 hobby servos on a PCA9685 board (I2C address 0x40, Adafruit PWM Servo Driver library),
// fed by fas-control over USB serial: pca9685:/dev/ttyACM0 (docs/actuators.md).
// Frames: servo_protocol.h. The board clamps every pulse to its own limits, and when no valid frame
// has come for WATCHDOG_MS it stops the pulses (a servo without pulses goes limp instead of fighting).
#include <Wire.h>
#include <Adafruit_PWMServoDriver.h>
extern "C" {
#include "servo_protocol.h"
}

const unsigned long WATCHDOG_MS = 500;
Adafruit_PWMServoDriver pwm = Adafruit_PWMServoDriver(0x40);
servo_rx rx;
unsigned long last_frame_ms = 0;
bool pulsing = false;

void setup() {
  Serial.begin(115200);
  pwm.begin();
  pwm.setOscillatorFrequency(25000000);
  pwm.setPWMFreq(50);                          // 20 ms servo period
  servo_rx_init(&rx);
}

void loop() {
  while (Serial.available() > 0) {
    if (servo_rx_byte(&rx, (uint8_t)Serial.read())) {
      for (uint8_t ch = 0; ch < SERVO_CHANNELS; ch++) {
        if (rx.target_qus[ch]) pwm.setPWM(ch, 0, servo_qus_to_ticks(rx.target_qus[ch]));
      }
      last_frame_ms = millis();
      pulsing = true;
    }
  }
  if (pulsing && millis() - last_frame_ms > WATCHDOG_MS) {
    for (uint8_t ch = 0; ch < SERVO_CHANNELS; ch++) pwm.setPWM(ch, 0, 4096);  // full off
    pulsing = false;
  }
}
