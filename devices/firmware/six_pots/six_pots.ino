// Six potentiometers on A0-A5 -> one text line per sample: "pot0=512 pot1=1023 ... pot5=0\n".
// fas-control: serial:/dev/ttyACM0?protocol=text&profile=arduino-six-pots  (docs/protocols.md)
void setup() { Serial.begin(115200); }
void loop() {
  for (int i = 0; i < 6; i++) {
    Serial.print(i ? " pot" : "pot"); Serial.print(i); Serial.print('='); Serial.print(analogRead(A0 + i));
  }
  Serial.print('\n');
  delay(10);  // ~100 samples a second
}
