"""Publishes a recording as a machine's gearwatch frames with iceoryx2's Python
bindings, paced, so that a running ``gearwatch-detect --machine M`` judges it: what a
data-acquisition program in Python does to feed the detector.

    GEARWATCH_IOX_PREFIX=... python examples/python/publish_frames.py run.csv \
        --machine m1 --pace 8

The recording is a CSV as ``gearctl record`` writes it: a header ``time_s,
angle_driving_rad, angle_driven_rad, <channel>_m_s2...``, one row per sample. Frames
are 1024 samples; the header carries the angles at each frame's first sample and the
speed over the frame. The payload has the model's channel layout (``--channels``, the
embedded gearbox's by default): each recorded channel at the place its name gives,
zeros elsewhere; the measurement channel is ``--measurement``. Waits for a subscriber
before the first frame; prints the frames sent and the pace kept.
"""

import argparse
import csv
import ctypes
import math
import sys
import time

import iceoryx2 as iox2

from gearwatch_frames import FORMAT_VERSION, FrameHeader, event_service, frame_service, node

FRAME = 1024
#: The embedded gearbox's channels, in payload order (x and y at each bearing node).
CHANNELS = [
    "driving_node2_x", "driving_node2_y", "driving_node13_x", "driving_node13_y",
    "driven_node2_x", "driven_node2_y", "driven_node13_x", "driven_node13_y",
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--machine", default="demo")
    ap.add_argument("--pace", type=float, default=1.0)
    ap.add_argument("--load-nm", type=float, default=50.0)
    ap.add_argument("--channels", default=",".join(CHANNELS))
    ap.add_argument("--measurement", default="driving_node13_x")
    ap.add_argument("--wait-s", type=float, default=30.0)
    a = ap.parse_args()
    layout = a.channels.split(",")
    if a.measurement not in layout:
        print(f"--measurement {a.measurement!r} is not among --channels", file=sys.stderr)
        return 2
    with open(a.file, newline="") as f:
        rows = csv.reader(f)
        head = next(rows)
        try:
            t_col, d_col, n_col = (head.index(k) for k in ("time_s", "angle_driving_rad", "angle_driven_rad"))
        except ValueError:
            print(f"{a.file}: not a gearctl recording (header {head})", file=sys.stderr)
            return 2
        where = {c.removesuffix("_m_s2"): i for i, c in enumerate(head) if c.endswith("_m_s2")}
        cols = [[] for _ in head]
        for r in rows:
            for i, v in enumerate(r):
                cols[i].append(float(v))
    fs = 1.0 / (cols[t_col][1] - cols[t_col][0])
    first = round(cols[t_col][0] * fs)
    src = [where.get(name) for name in layout]
    n = node("py-publish-frames")
    svc = frame_service(n, a.machine)
    pub = svc.publisher_builder().initial_max_slice_len(len(layout) * FRAME).create()
    notifier = event_service(n, a.machine).notifier_builder().create()
    t0 = time.monotonic()
    while svc.dynamic_config.number_of_subscribers == 0:
        if time.monotonic() - t0 > a.wait_s:
            print(f"no subscriber to {a.machine!r} within {a.wait_s} s", file=sys.stderr)
            return 1
        time.sleep(0.05)
    frames = len(cols[t_col]) // FRAME
    frame_s = FRAME / fs
    start = time.monotonic()
    late = 0
    for k in range(frames):
        i = k * FRAME
        end = min(i + FRAME, len(cols[d_col]) - 1)
        speed = (cols[d_col][end] - cols[d_col][i]) / ((end - i) / fs) * 60.0 / (2.0 * math.pi)
        sample = pub.loan_slice_uninit(len(layout) * FRAME)
        buf = (ctypes.c_float * (len(layout) * FRAME)).from_address(sample.payload().as_ptr())
        for c, s in enumerate(src):
            if s is not None:
                buf[c * FRAME : (c + 1) * FRAME] = cols[s][i : i + FRAME]
            else:
                buf[c * FRAME : (c + 1) * FRAME] = [0.0] * FRAME
        h = sample.user_header().contents
        h.version = FORMAT_VERSION
        h.channels = len(layout)
        h.samples = FRAME
        h.measurement_channel = layout.index(a.measurement)
        h.sequence = k
        h.first_sample = first + i
        h.sample_rate_hz = fs
        h.send_time_ns = time.monotonic_ns()
        h.speed_rpm = speed
        h.load_nm = a.load_nm
        h.angle_driving_rad = cols[d_col][i]
        h.angle_driven_rad = cols[n_col][i]
        h.crack_state_id = 0
        h.crack_since_sample = 0
        sample.assume_init().send()
        notifier.notify()
        due = start + (k + 1) * frame_s / a.pace
        now = time.monotonic()
        if now > due + frame_s / a.pace:
            late += 1
        elif now < due:
            time.sleep(due - now)
    wall = time.monotonic() - start
    print(
        f"published {frames} frames in {wall:.2f} s: pace {frames * frame_s / wall:.2f} "
        f"(asked {a.pace}), {late} frame(s) more than a frame late"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
