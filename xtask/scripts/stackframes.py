#!/usr/bin/env python3
"""Stack frames of the workspace's functions in a release binary, largest first.

usage: stackframes.py BIN [MIN_BYTES]   (default 4096; needs objdump and c++filt)

A function whose frame is larger than a page probes every page of it on each call
(`sub $0x1000,%rsp` in a loop). On the navigator's per-sample path that costs as much as
real work: session 22 found `Navigator::push` with a 76 KiB frame (a whole-PDR move of
the post-fault check inlined into it), docs/results.md `## Session 22 (lead)`. Per-walk
functions (`Navigator::on`, the survey passes, the runners) may have large frames.
"""
import re
import subprocess
import sys

CRATES = ("fusion", "ins_pdr", "mm_gn", "mag_map", "baselines", "magloc", "sensor_log")


def main():
    binary = sys.argv[1]
    min_bytes = int(sys.argv[2]) if len(sys.argv) > 2 else 4096
    dis = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", binary],
        capture_output=True, text=True, check=True,
    ).stdout
    frames = {}
    fn = None
    for line in dis.splitlines():
        m = re.match(r"^[0-9a-f]+ <(.*)>:$", line)
        if m:
            fn = m.group(1)
            continue
        m = re.search(r"sub\s+\$0x([0-9a-f]+),%r(sp|11)", line)
        if m and fn:
            frames[fn] = max(frames.get(fn, 0), int(m.group(1), 16))
    names = [n for n, v in frames.items() if v >= min_bytes]
    demangled = subprocess.run(
        ["c++filt"], input="\n".join(names), capture_output=True, text=True, check=True
    ).stdout.splitlines()
    rows = sorted(zip(names, demangled), key=lambda r: -frames[r[0]])
    for name, dem in rows:
        if any(dem.startswith(c + "::") or ("<" + c + "::") in dem or (" " + c + "::") in dem for c in CRATES):
            print(f"{frames[name]:8d}  {dem}")


if __name__ == "__main__":
    main()
