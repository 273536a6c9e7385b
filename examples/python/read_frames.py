"""Reads a machine's gearwatch frames with iceoryx2's Python bindings and prints one
line per frame: sequence, first sample, speed, both shaft angles and the measurement
channel's RMS. Stops after ``--frames`` frames (or on Ctrl-C).

    GEARWATCH_IOX_PREFIX=... python examples/python/read_frames.py --machine demo

The element count of a received sample comes from the header (channels x samples):
the 0.10 bindings' ``payload()`` slice of f32 reports its length in bytes.
"""

import argparse
import ctypes
import math
import sys
import time

import iceoryx2 as iox2

from gearwatch_frames import FORMAT_VERSION, frame_service, node


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machine", default="demo")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--timeout-s", type=float, default=30.0)
    a = ap.parse_args()
    n = node("py-read-frames")
    sub = frame_service(n, a.machine).subscriber_builder().create()
    seen, last = 0, time.monotonic()
    while seen < a.frames:
        sample = sub.receive()
        if sample is None:
            if time.monotonic() - last > a.timeout_s:
                print(f"no frame from {a.machine!r} within {a.timeout_s} s", file=sys.stderr)
                return 1
            time.sleep(0.005)
            continue
        last = time.monotonic()
        h = sample.user_header().contents
        if h.version != FORMAT_VERSION:
            print(f"frame format {h.version}, this reader knows {FORMAT_VERSION}", file=sys.stderr)
            return 1
        count = h.channels * h.samples
        data = (ctypes.c_float * count).from_address(sample.payload().as_ptr())
        ch = h.measurement_channel
        x = data[ch * h.samples : (ch + 1) * h.samples]
        rms = math.sqrt(sum(v * v for v in x) / len(x))
        print(
            f"frame {h.sequence} sample {h.first_sample} fs {h.sample_rate_hz:.0f} Hz "
            f"speed {h.speed_rpm:.1f} rpm angles {h.angle_driving_rad:.4f} "
            f"{h.angle_driven_rad:.4f} rad rms {rms:.3f} m/s2 ({h.channels} x {h.samples})"
        )
        sys.stdout.flush()
        del sample
        seen += 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
