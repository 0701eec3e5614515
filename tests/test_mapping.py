"""Mapping engine: curves, calibration, filters, takeover, encoders, buttons, actions, combination."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fas_control.events import ControlEvent
from fas_control.mapping import Action, MappingEngine, parse_mapping
from fas_control.mapping.curves import calibrate, make_curve
from fas_control.mapping.filters import Hysteresis, OneEuro, end_deadband
from fas_control.mapping.takeover import takeover_step

MS = 1_000_000


def engine(bindings: str, combine: str = "sum") -> MappingEngine:
    text = f'combine = "{combine}"\n[devices]\nbox = {{ spec = "sim:midi" }}\n{bindings}'
    return MappingEngine(parse_mapping(text, "test.toml"))


def move(control: str, value: float, t_ms: float = 0.0, kind: str = "abs", raw=None) -> ControlEvent:
    return ControlEvent(int(t_ms * MS), "box", control, raw if raw is not None else value, value, kind)


def feed(eng: MappingEngine, events) -> list[Action]:
    actions = []
    for event in events:
        actions += eng.handle(event)
    return actions


# --- curves and calibration -------------------------------------------------------------------
def test_curves_shapes():
    x = np.linspace(0, 1, 11)
    assert np.allclose(make_curve("linear")(x), x)
    assert np.allclose(make_curve("gamma", 2.0)(x), x ** 2)
    s = make_curve("s-curve", 3.0)
    assert s(0.5) == pytest.approx(0.5) and s(0.25) == pytest.approx(0.5 * 0.5 ** 3)
    assert np.allclose(s(x) + s(1 - x), 1.0)            # point symmetry about (0.5, 0.5)
    pts = make_curve([[0.0, 0.0], [0.5, 0.2], [1.0, 1.0]])
    assert pts(0.25) == pytest.approx(0.1) and pts(0.75) == pytest.approx(0.6)


def test_calibration_and_deadband():
    assert calibrate(0.2, 0.2, 0.8) == 0.0 and calibrate(0.5, 0.2, 0.8) == pytest.approx(0.5)
    assert calibrate(0.95, 0.2, 0.8) == 1.0
    assert end_deadband(0.01, 0.02, 0.05) == 0.0 and end_deadband(0.96, 0.02, 0.05) == 1.0
    assert end_deadband(0.02 + 0.93 / 2, 0.02, 0.05) == pytest.approx(0.5)


def test_binding_chain_raw_calibration_curve_output_invert():
    eng = engine('''
[[binding]]
control = "box.pot0"
target = "jaw"
raw = [100, 900]
curve = "gamma"
gamma = 2.0
output = [1.0, 3.0]
[[binding]]
control = "box.pot1"
target = "AU12"
invert = true
input = [0.1, 0.9]
''')
    eng.handle(move("pot0", 0.0, raw=500))             # raw 500 -> 0.5 -> 0.25 -> 1.5
    eng.handle(move("pot1", 0.3))                       # (0.3-0.1)/0.8 = 0.25 -> inverted 0.75
    assert eng.state.jaw == pytest.approx(1.5)
    assert eng.state.aus["12"] == pytest.approx(0.75)


# --- soft takeover ------------------------------------------------------------------------------
def test_takeover_step_pickup_slow_and_fast_both_directions():
    # slow move up from below: holds until the reading reaches the value
    value, engaged, prev = 0.5, False, None
    for reading in np.arange(0.20, 0.49, 0.01):
        value, engaged = takeover_step("pickup", value, engaged, prev, float(reading), 0, 1, 0.005)
        prev = float(reading)
        assert (value, engaged) == (0.5, False)
    value, engaged = takeover_step("pickup", value, engaged, prev, 0.503, 0, 1, 0.005)
    assert engaged and value == 0.503
    # fast jump past the value, upwards and downwards
    assert takeover_step("pickup", 0.5, False, 0.2, 0.9, 0, 1, 0.005) == (0.9, True)
    assert takeover_step("pickup", 0.5, False, 0.9, 0.1, 0, 1, 0.005) == (0.1, True)
    # moving away does not pick up
    assert takeover_step("pickup", 0.5, False, 0.8, 0.9, 0, 1, 0.005) == (0.5, False)


def test_takeover_scale_moves_toward_the_end_and_meets():
    value, engaged, prev = 0.8, False, 0.2
    value, engaged = takeover_step("scale", value, engaged, prev, 0.6, 0, 1, 0.001)
    # heading up from 0.2 to 0.6: half-way to the top, so the value goes half-way from 0.8 to 1
    assert not engaged and value == pytest.approx(0.8 + 0.4 * (0.2 / 0.8))
    value, engaged = takeover_step("scale", value, engaged, 0.6, 1.0, 0, 1, 0.001)
    assert engaged and value == 1.0
    # heading down: the value scales toward 0
    value, engaged = takeover_step("scale", 0.3, False, 0.9, 0.45, 0, 1, 0.001)
    assert value == pytest.approx(0.15) and not engaged


def _pickup_engine():
    return engine('''
[[binding]]
control = "box.f1"
target = "AU12"
takeover = "pickup"
[[binding]]
control = "box.snap"
target = "action:snapshot"
slot = 1
[[binding]]
control = "box.recall"
target = "action:recall"
slot = 1
''')


@pytest.mark.parametrize("start, path, picks_at", [
    (0.2, [0.3, 0.4, 0.45, 0.52, 0.6], 3),     # slow move up crosses 0.5 between 0.45 and 0.52
    (0.9, [0.8, 0.7, 0.6, 0.49, 0.3], 3),      # slow move down
    (0.1, [0.95, 0.9], 0),                      # one fast jump past the value
    (0.95, [0.05, 0.1], 0),                     # fast jump down
])
def test_engine_pickup_after_recall(start, path, picks_at):
    eng = _pickup_engine()
    eng.handle(move("f1", 0.5))                 # engaged at start: the face follows
    eng.handle(move("snap", 1.0, kind="button"))
    eng.handle(move("f1", start))
    assert eng.state.aus["12"] == pytest.approx(start)
    eng.handle(move("recall", 1.0, kind="button"))
    assert eng.state.aus["12"] == pytest.approx(0.5)
    for i, x in enumerate(path):
        eng.handle(move("f1", x))
        expected = x if i >= picks_at else 0.5
        assert eng.state.aus["12"] == pytest.approx(expected), i


# --- One Euro -----------------------------------------------------------------------------------
def paper_one_euro(samples, min_cutoff, beta, d_cutoff):
    """Casiez et al. 2012, written out from the paper's pseudo-code (independent of the package)."""
    def alpha(rate, cutoff):
        tau = 1.0 / (2 * math.pi * cutoff)
        return 1.0 / (1.0 + tau * rate)
    out, x_hat, dx_hat, t_prev = [], None, 0.0, None
    for t, x in samples:
        if x_hat is None:
            x_hat = x
        else:
            rate = 1.0 / (t - t_prev)
            dx = (x - x_hat) * rate
            dx_hat = alpha(rate, d_cutoff) * dx + (1 - alpha(rate, d_cutoff)) * dx_hat
            cutoff = min_cutoff + beta * abs(dx_hat)
            x_hat = alpha(rate, cutoff) * x + (1 - alpha(rate, cutoff)) * x_hat
        t_prev = t
        out.append(x_hat)
    return out


def test_one_euro_matches_hand_computed_first_steps():
    f = OneEuro(min_cutoff=1.0, beta=0.0, d_cutoff=1.0, rate=100.0)
    assert f(0.0, 0) == 0.0
    # second sample 10 ms later: alpha = 1 / (1 + tau/Te), tau = 1/(2 pi), Te = 0.01
    a = 1.0 / (1.0 + (1.0 / (2 * math.pi)) / 0.01)
    assert f(1.0, 10 * MS) == pytest.approx(a, abs=1e-12)
    assert a == pytest.approx(0.0591174, abs=1e-6)


def test_one_euro_in_engine_matches_paper():
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(4, 9, 80))            # ms, all gaps shorter than the 10 ms hold period
    xs = np.clip(0.5 + 0.3 * np.sin(times / 150) + rng.normal(0, 0.01, times.size), 0, 1)
    eng = engine('''
[[binding]]
control = "box.f1"
target = "AU12"
smoothing = { min_cutoff = 1.2, beta = 0.4, d_cutoff = 1.0 }
''')
    expected = paper_one_euro([(t / 1000.0, float(x)) for t, x in zip(times, xs)], 1.2, 0.4, 1.0)
    got = []
    for t, x in zip(times, xs):
        eng.handle(ControlEvent(int(round(t * MS)), "box", "f1", float(x), float(x)))
        got.append(eng.state.aus["12"])
    # the engine's times are whole nanoseconds; the paper's here are float ms / 1000
    assert np.allclose(got, expected, atol=1e-6)
    assert np.std(np.diff(got)) < np.std(np.diff(xs))    # and it does smooth


def test_one_euro_settles_and_is_independent_of_tick_rate():
    text = '''
[[binding]]
control = "box.f1"
target = "AU12"
smoothing = { min_cutoff = 0.5, beta = 0.0 }
'''
    a, b = engine(text), engine(text)
    for eng in (a, b):
        eng.handle(move("f1", 0.0, 0))
        eng.handle(move("f1", 1.0, 10))
    lagging = a.state.aus["12"]
    assert lagging < 0.1
    for t in range(11, 3000, 7):                       # a ticks often, b once
        a.tick(t * MS)
    b.tick(2999 * MS)
    assert a.state.aus["12"] == b.state.aus["12"] > 0.99
    for eng in (a, b):
        eng.handle(move("f1", 0.4, 3500))
    assert a.state.aus["12"] == b.state.aus["12"]
    a.tick(3560 * MS)                                  # a frame time ahead of an event still queued
    for eng in (a, b):
        eng.handle(move("f1", 0.6, 3530))
    assert a.state.aus["12"] == b.state.aus["12"]


# --- hysteresis -----------------------------------------------------------------------------------
def test_hysteresis_holds_a_jittering_pot_still():
    rng = np.random.default_rng(7)
    eng = engine('''
[[binding]]
control = "box.pot0"
target = "AU1"
hysteresis = 0.01
''')
    eng.handle(move("pot0", 0.5))
    values = set()
    for i, x in enumerate(0.5 + rng.uniform(-0.008, 0.008, 200)):
        eng.handle(move("pot0", float(x), i))
        values.add(eng.state.aus["1"])
    assert values == {0.5}
    eng.handle(move("pot0", 0.53))                    # a real move passes
    assert eng.state.aus["1"] == pytest.approx(0.53)
    h = Hysteresis(0.05)
    assert [h(v) for v in (0.5, 0.52, 0.97, 1.0, 0.98)] == [0.5, 0.5, 0.97, 1.0, 1.0]


# --- relative encoders ----------------------------------------------------------------------------
def test_relative_encoder_accumulates_with_step_and_limits():
    eng = engine('''
[[binding]]
control = "box.enc1"
target = "jaw"
step = 0.05
[[binding]]
control = "box.enc2"
target = "AU12"
step = 0.1
invert = true
''')
    feed(eng, [move("enc1", 3, kind="rel"), move("enc1", -1, kind="rel")])
    assert eng.state.jaw == pytest.approx(2 * 0.05 * 4.0)          # step is a fraction of 0..4
    feed(eng, [move("enc1", 100, kind="rel")])
    assert eng.state.jaw == 4.0
    feed(eng, [move("enc1", -500, kind="rel")])
    assert eng.state.jaw == 0.0
    feed(eng, [move("enc2", -4, kind="rel")])
    assert eng.state.aus["12"] == pytest.approx(0.4)


@pytest.mark.parametrize("encoding", ["twos_complement", "binary_offset", "sign_magnitude"])
def test_relative_encoder_modes_through_the_midi_decoder(encoding):
    midi = pytest.importorskip("fas_control.devices.midi")
    from fas_control.devices.profiles import ControlSpec, Profile
    profile = Profile("enc", "midi", controls={"enc1": ControlSpec("ch1.cc16", "rel", encoding)})
    decoder = midi.MidiDecoder("box", profile)
    eng = engine('[[binding]]\ncontrol = "box.ch1.cc16"\ntarget = "AU12"\nstep = 0.01\n')
    total = 0
    for i, steps in enumerate([5, 3, -2, 20, -7, 1]):
        total += steps
        for event in decoder.feed_bytes([0xB0, 16, midi.encode_relative(steps, encoding)], i * MS):
            eng.handle(event)
        assert eng.state.aus["12"] == pytest.approx(total * 0.01), (encoding, i)


# --- combination -------------------------------------------------------------------------------------
@pytest.mark.parametrize("rule, expected", [("sum", 1.0), ("max", 0.7)])
def test_combination_rule(rule, expected):
    eng = engine('''
[[binding]]
control = "box.f1"
target = "AU12"
[[binding]]
control = "box.f2"
target = "AU12"
''', combine=rule)
    feed(eng, [move("f1", 0.7), move("f2", 0.6)])
    assert eng.state.aus["12"] == pytest.approx(expected)
    feed(eng, [move("f2", 0.1)])
    assert eng.state.aus["12"] == pytest.approx(0.8 if rule == "sum" else 0.7)


# --- buttons and actions ---------------------------------------------------------------------------
def test_button_modes():
    eng = engine('''
[[binding]]
control = "box.b1"
target = "emotion:happiness"
[[binding]]
control = "box.b2"
target = "emotion:sadness"
mode = "toggle"
[[binding]]
control = "box.b3"
target = "emotion:fear"
mode = "trigger"
output = [0.0, 0.6]
[[binding]]
control = "box.cc9"
target = "emotion:anger"
mode = "toggle"
''')
    press = lambda c: [move(c, 1.0, kind="button"), move(c, 0.0, kind="button")]  # noqa: E731
    eng.handle(move("b1", 1.0, kind="button"))
    assert eng.state.emotions["happiness"] == 1.0
    eng.handle(move("b1", 0.0, kind="button"))
    assert eng.state.emotions["happiness"] == 0.0
    feed(eng, press("b2"))
    assert eng.state.emotions["sadness"] == 1.0
    feed(eng, press("b2"))
    assert eng.state.emotions["sadness"] == 0.0
    feed(eng, press("b3") + press("b3"))
    assert eng.state.emotions["fear"] == pytest.approx(0.6)
    feed(eng, [move("cc9", 1.0), move("cc9", 0.9), move("cc9", 0.0)])   # a CC button: one press
    assert eng.state.emotions["anger"] == 1.0


ACTIONS = '''
[[binding]]
control = "box.f1"
target = "muscle:zygomatic_major_left"
takeover = "pickup"
[[binding]]
control = "box.f1"
in_layer = "shift"
target = "jaw"
takeover = "pickup"
[[binding]]
control = "box.shift"
target = "action:layer"
layer = "shift"
[[binding]]
control = "box.rec12"
target = "action:record_au"
slot = 12
[[binding]]
control = "box.sel6"
target = "action:select_slot"
slot = 6
[[binding]]
control = "box.store"
target = "action:record_selected"
[[binding]]
control = "box.log"
target = "action:record_toggle"
[[binding]]
control = "box.reset"
target = "action:reset"
'''


def press(control):
    return [move(control, 1.0, kind="button"), move(control, 0.0, kind="button")]


def test_actions_returned_to_the_outside():
    eng = engine(ACTIONS)
    assert feed(eng, press("rec12")) == [Action("record_au", {"slot": 12})]
    assert feed(eng, press("store")) == []                      # nothing selected yet
    feed(eng, press("sel6"))
    assert eng.selected_slot == 6
    assert feed(eng, press("store")) == [Action("record_au", {"slot": 6})]
    assert feed(eng, press("log")) == [Action("record_start")]
    assert feed(eng, press("log")) == [Action("record_stop")]


def test_reset_and_layer_toggle_with_takeover():
    eng = engine(ACTIONS)
    eng.handle(move("f1", 0.5))
    assert eng.state.muscles["zygomatic_major_left"] == pytest.approx(1.0)
    feed(eng, press("shift"))                                   # f1 now drives the jaw, which is at 0
    assert eng.layers == ["shift"]
    eng.handle(move("f1", 0.6))
    assert eng.state.jaw == 0.0 and eng.state.muscles["zygomatic_major_left"] == pytest.approx(1.0)
    feed(eng, [move("f1", 0.2), move("f1", 0.0)])               # pick the jaw up at 0
    eng.handle(move("f1", 0.25))
    assert eng.state.jaw == pytest.approx(1.0)
    feed(eng, press("shift"))                                   # back: the muscle is at 1.0, the fader at 0.25
    eng.handle(move("f1", 0.3))
    assert eng.state.muscles["zygomatic_major_left"] == pytest.approx(1.0)
    eng.handle(move("f1", 0.55))                                # crossed 0.5 -> picked up
    assert eng.state.muscles["zygomatic_major_left"] == pytest.approx(1.1)
    feed(eng, press("reset"))
    assert eng.state.muscles["zygomatic_major_left"] == 0.0 and eng.state.jaw == 0.0


def test_state_depends_only_on_events():
    rng = np.random.default_rng(11)
    text = ACTIONS + '''
[[binding]]
control = "box.f2"
target = "AU12"
smoothing = { min_cutoff = 1.0, beta = 0.2 }
hysteresis = 0.005
'''
    events = []
    for i in range(300):
        c = ["f1", "f2", "shift", "reset"][int(rng.integers(0, 4))]
        kind = "button" if c in ("shift", "reset") else "abs"
        events.append(move(c, float(rng.uniform()) if kind == "abs" else float(rng.integers(0, 2)), i * 3.7, kind))
    a, b = engine(text), engine(text)
    feed(a, events)
    for e in events:
        b.handle(e)
        b.tick(e.t_ns + 1)
    assert a.state == b.state


# --- properties --------------------------------------------------------------------------------------
readings = st.lists(st.floats(0.0, 1.0), min_size=1, max_size=40)


@settings(max_examples=150, deadline=None)
@given(value=st.floats(0.0, 1.0), path=readings, mode=st.sampled_from(["pickup", "scale"]))
def test_takeover_never_jumps_before_it_meets_the_fader(value, path, mode):
    """Until engaged the value only stays (pickup) or moves toward the fader's end (scale); once
    the fader has reached or crossed it, the value follows the fader exactly."""
    engaged, previous = False, None
    for reading in path:
        before = value
        value, now_engaged = takeover_step(mode, value, engaged, previous, reading, 0.0, 1.0, 0.01)
        if engaged:
            assert now_engaged and value == reading
        elif not now_engaged:
            if mode == "pickup":
                assert value == before
            else:
                assert 0.0 <= value <= 1.0
                if previous is not None and reading > previous:
                    assert value >= before
                if previous is not None and reading < previous:
                    assert value <= before
        engaged, previous = now_engaged, reading


@settings(max_examples=100, deadline=None)
@given(points=st.lists(st.floats(0.0, 1.0), min_size=2, max_size=6, unique=True),
       name=st.sampled_from(["linear", "gamma", "s-curve"]), g=st.floats(0.2, 5.0))
def test_named_curves_are_monotonic_and_fix_the_ends(points, name, g):
    curve = make_curve(name, g)
    x = np.linspace(0.0, 1.0, 101)
    y = curve(x)
    assert y[0] == pytest.approx(0.0) and y[-1] == pytest.approx(1.0)
    assert np.all(np.diff(y) >= -1e-12)
    xs = sorted(points)
    pts = make_curve([[a, a * a] for a in xs])
    assert pts(xs[0]) == pytest.approx(xs[0] ** 2) and pts(xs[-1]) == pytest.approx(xs[-1] ** 2)
