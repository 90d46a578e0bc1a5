#!/usr/bin/env python3
"""Bridge a Lab Streaming Layer (LSL) gyroscope stream into gaitcue.

The Rust `lsl` crate does not build here (its bundled liblsl needs a Boost that breaks), so gaitcue reads
LSL through this bridge: it resolves an LSL stream, pulls its samples with their LSL timestamps and prints
them in gaitcue's stream line format `t_s,gyr_x,gyr_y,gyr_z` on standard output:

    python3 -m pip install pylsl            # the wheel ships liblsl itself
    python3 lsl_bridge.py --type Gyro | gaitcue run --input stdin --target-hz 1.0 --audio card

  --name NAME / --type TYPE   which stream (first match); default: the first stream of type Gyro
  --channels I,J,K            the stream's channels holding gyro x, y, z (default 0,1,2)
  --scale S                   multiply the values (e.g. 57.29578 for rad/s -> deg/s; or use gaitcue --units)
  --fake SECONDS              instead, publish a synthetic walking stream for SECONDS (for trying it out)

Timestamps are LSL's (seconds on the sender's clock, corrected to this machine's LSL clock), so jitter,
gaps and reordering are handled by gaitcue exactly as for any other input. The bridge ends the gaitcue
stream with an `EOF` line when the LSL stream is lost for --timeout seconds (default: never).
"""

import argparse
import math
import sys
import time


def fake_outlet(seconds, rate=100.0, stride_hz=0.9):
    import pylsl

    info = pylsl.StreamInfo("gaitcue-fake-thigh", "Gyro", 3, rate, "float32", "gaitcue-fake")
    outlet = pylsl.StreamOutlet(info)
    t0 = time.time()
    n = 0
    while n / rate < seconds:
        due = t0 + n / rate
        now = time.time()
        if due > now:
            time.sleep(due - now)
        t = n / rate
        w = 2 * math.pi * stride_hz * t
        outlet.push_sample([120 * math.sin(w) + 35 * math.sin(2 * w + 1), 0.0, 0.0])
        n += 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--name")
    ap.add_argument("--type", default="Gyro")
    ap.add_argument("--channels", default="0,1,2")
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--timeout", type=float, default=None)
    ap.add_argument("--resolve-timeout", type=float, default=30.0)
    ap.add_argument("--fake", type=float, default=None)
    a = ap.parse_args()
    if a.fake is not None:
        fake_outlet(a.fake)
        return 0
    import pylsl

    prop, value = ("name", a.name) if a.name else ("type", a.type)
    streams = pylsl.resolve_byprop(prop, value, timeout=a.resolve_timeout)
    if not streams:
        print(f"lsl_bridge: no LSL stream with {prop}={value}", file=sys.stderr)
        return 1
    inlet = pylsl.StreamInlet(streams[0], processing_flags=pylsl.proc_clocksync)
    ch = [int(c) for c in a.channels.split(",")]
    print(f"lsl_bridge: reading {streams[0].name()} ({streams[0].channel_count()} ch)", file=sys.stderr)
    out = sys.stdout
    while True:
        sample, ts = inlet.pull_sample(timeout=a.timeout if a.timeout else 1e9)
        if sample is None:
            out.write("EOF\n")
            out.flush()
            return 0
        g = [sample[i] * a.scale if i < len(sample) else float("nan") for i in ch]
        out.write(f"{ts!r},{g[0]!r},{g[1]!r},{g[2]!r}\n")
        out.flush()


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (BrokenPipeError, KeyboardInterrupt):
        sys.exit(0)
