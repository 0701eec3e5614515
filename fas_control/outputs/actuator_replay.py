"""Replaying a take to the actuators: the live loop's own evaluations (its `actuate` records) in log
order, so the command stream is the same bit for bit; a take without them (an older log, OpenFace,
MIDI) gets evaluations on the bank's steady grid instead."""
from __future__ import annotations

import time

from fas_control.events import ControlEvent
from fas_control.pipeline import feed_frame

ACTUATE = "actuate"


def _is_actuate(item) -> bool:
    return (isinstance(item, dict) and item.get("type") == ACTUATE and isinstance(item.get("t_ns"), int)
            and item.get("op") in ("step", "arm", "disarm", "estop"))


def has_actuate_records(take) -> bool:
    return any(_is_actuate(item) for item in take.iter_items())


def schedule(take, rate_hz: float, arm: bool = False):
    """The take as ControlEvents, ("frame", k, t) and ("actuate", t, op) items in the order to apply
    them (streamed: a long take is never held in memory)."""
    if has_actuate_records(take):
        for item in take.iter_items():
            if isinstance(item, ControlEvent):
                yield item
            elif isinstance(item, dict) and item.get("type") == "frame" and isinstance(item.get("t_ns"), int) \
                    and isinstance(item.get("k"), int):
                yield ("frame", item["k"], item["t_ns"])
            elif _is_actuate(item):
                yield (ACTUATE, item["t_ns"], item["op"])
        return
    start = take.start_ns
    end = take.end_ns
    period = 1e9 / rate_hz
    pending = None
    events = iter(take.iter_events())
    j = 0
    while True:
        t = start + int(round(j * period))
        while True:
            if pending is None:
                pending = next(events, None)
            if pending is None or pending.t_ns > t:
                break
            yield pending
            end = max(end, pending.t_ns)
            pending = None
        yield ("tick", t)
        yield (ACTUATE, t, "arm" if arm and j == 0 else "step")
        if t >= end and pending is None:
            return
        j += 1


def replay_to_actuators(take, pipeline, driver, realtime: bool = True, speed: float = 1.0, arm: bool = False,
                        stop=None) -> int:
    """Walk the schedule through the pipeline and the driver (actuators, and frame sinks at frame marks);
    real time paces it on the wall clock. Returns the number of actuator evaluations."""
    import gc
    import sys

    from fas_control.live.loop import SWITCH_INTERVAL_S

    switch_interval = sys.getswitchinterval()
    if realtime:  # a busy render thread hands the GIL over soon, and no full collection stalls a command
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        gc.collect()
        gc.freeze()
    try:
        return _replay(take, pipeline, driver, realtime, speed, arm, stop)
    finally:
        if realtime:
            sys.setswitchinterval(switch_interval)
            gc.unfreeze()


def _replay(take, pipeline, driver, realtime, speed, arm, stop) -> int:
    rate = max((s.rate_hz for s in driver.servo_sinks), default=50.0)
    items = schedule(take, rate, arm)
    wall0 = first = None
    count = 0
    batch: list[ControlEvent] = []
    for item in items:
        if stop is not None and stop.is_set():
            break
        if isinstance(item, ControlEvent):
            batch.append(item)
            continue
        feed_frame(pipeline, batch)  # the batches the live loop applied: the events before each record
        batch = []
        t = item[1] if item[0] != "frame" else item[2]
        if realtime:
            if wall0 is None:
                wall0, first = time.monotonic_ns(), t
            wait = (wall0 + (t - first) / speed - time.monotonic_ns()) / 1e9
            if wait > 0:
                time.sleep(wait)
        if item[0] == "tick":
            pipeline.tick(t)
        elif item[0] == "frame":
            pipeline.tick(t)
            if driver.frame_sinks or driver.image_sinks:
                driver.push(driver.sample(pipeline, item[1], t))
        else:
            driver.actuate(pipeline, t, item[2])
            count += 1
    return count


def park(pipeline, driver, t_ns: int, timeout_s: float = 5.0, realtime: bool = True) -> int:
    """E-stop and step on the bank's grid until every actuator rests on its default (or timeout)."""
    sinks = driver.servo_sinks
    if not sinks or all(s.at_rest for s in sinks):
        return 0
    period = int(1e9 / max(s.rate_hz for s in sinks))
    driver.actuate(pipeline, t_ns, "estop")
    n, t = 1, t_ns
    while not all(s.at_rest for s in sinks) and t - t_ns < timeout_s * 1e9:
        t += period
        if realtime:
            time.sleep(period / 1e9)
        driver.actuate(pipeline, t, "step")
        n += 1
    return n
