"""A blink (AU45) from a button at full speed: the shipped nanoKONTROL2 mapping closes both eyes on the
frame the button is pressed and opens them on the frame it is released (no smoothing, no ramp)."""
import numpy as np

from fas_control.events import ControlEvent
from fas_control.paths import config_path
from fas_control.pipeline import Pipeline

MS = 1_000_000


def _lid_gap(pipeline, side):
    v = pipeline.vertices()
    lm = pipeline.face.landmarks
    return float(np.linalg.norm(v[lm[f"upper_lid_{side}"]] - v[lm[f"lower_lid_{side}"]]))


def test_mute8_blinks_on_the_frame_it_is_pressed_and_opens_on_release():
    pipeline = Pipeline.build("default", mapping_path=config_path("mappings", "nanokontrol2.toml"), resolution=3000)
    (blink,) = [b for b in pipeline.mapping.bindings if b.mode == "momentary" and str(b.target) == "AU45"]
    open_gap = {side: _lid_gap(pipeline, side) for side in ("left", "right")}
    assert min(open_gap.values()) > 0.2

    for t_ms, pressed in ((100, 1.0), (117, 0.0), (134, 1.0), (151, 0.0)):  # a press each frame at 60 fps
        pipeline.feed(ControlEvent(t_ms * MS, blink.device, blink.control, int(pressed * 127), pressed, "button"))
        pipeline.tick(t_ms * MS)
        assert pipeline.state.aus["45"] == pressed
        for side in ("left", "right"):
            gap = _lid_gap(pipeline, side)
            if pressed:
                assert gap < 0.02 * open_gap[side], f"{side} eye not closed on the press frame: gap {gap:.3f}"
            else:
                assert abs(gap - open_gap[side]) < 1e-9, f"{side} eye not open again on release"
