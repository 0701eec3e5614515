"""Soundtracks (issue 12.4/12.5): reading audio files (soundfile), playing them with a clock
(sounddevice, or a clock-only sink without a sound card), muxing into videos, and the envelope
that drives a jaw."""
