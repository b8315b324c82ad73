#!/usr/bin/env python3
"""Runs a command (wrk) and says where the machine's CPU time went meanwhile.

    cpu.py SERVER_PID OUT_FILE -- COMMAND [ARGS...]

Passes the command's output through and exits with its status; appends one
line to OUT_FILE:

    CPU wall_s=W server=S wrk=K postgres=P kernel=T other=O unattributed=U other_top=NAME:C,...

each in cores (CPU seconds / wall seconds): the server process (all its
threads), the command itself (its rusage), every `postgres` process, the
kernel (its threads, and interrupt and softirq time from /proc/stat, where
loopback traffic is handled), every other process (read from /proc every
0.25 s, so processes that start and end during the run count too), and
what is left of the machine's busy time (short-lived processes, rounding).
On a machine that does nothing else `other` stays near 0; a compiler or a
test suite running beside the benchmark shows up there (other_top names the
busiest) and makes the run noisy.
Linux only; standard library only.
"""

import os
import subprocess
import sys
import time

HZ = os.sysconf("SC_CLK_TCK")
# How often the process table is read (a process that lives less than this
# may be missed, and lands in `unattributed`).
SAMPLE_S = 0.25


def stat_ticks():
    """(busy, interrupts) ticks of the whole machine from /proc/stat."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    # user nice system idle iowait irq softirq steal [guest guest_nice]
    # (guest time is already inside user; steal is another VM's, not ours)
    return v[0] + v[1] + v[2] + v[5] + v[6], v[5] + v[6]


def proc_ticks(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            data = f.read()
    except OSError:
        return None, None
    comm = data[data.index("(") + 1 : data.rindex(")")]
    rest = data[data.rindex(")") + 2 :].split()
    # field 4 (ppid) is rest[1]; fields 14 and 15 (utime, stime) are rest[11], rest[12].
    # Kernel threads are kthreadd (pid 2) and its children.
    if str(pid) == "2" or rest[1] == "2":
        comm = "[kernel]"
    return comm, int(rest[11]) + int(rest[12])


def all_ticks():
    """{pid: (comm, ticks)} of every process."""
    out = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            comm, t = proc_ticks(d)
            if comm is not None:
                out[d] = (comm, t)
    return out


def main():
    if len(sys.argv) < 5 or sys.argv[3] != "--":
        sys.exit("usage: cpu.py SERVER_PID OUT_FILE -- COMMAND [ARGS...]")
    server, out_file, cmd = sys.argv[1], sys.argv[2], sys.argv[4:]
    me = str(os.getpid())
    t0 = time.monotonic()
    busy0, irq0 = stat_ticks()
    # pid -> [comm, ticks at the start (0 for a process born later), last ticks seen]
    seen = {pid: [c, t, t] for pid, (c, t) in all_ticks().items()}
    child = subprocess.Popen(cmd)

    def sample():
        for p, (c, t) in all_ticks().items():
            e = seen.get(p)
            if e is None or e[0] != c:
                seen[p] = [c, 0, t]
            else:
                e[2] = t

    while True:
        pid, status, usage = os.wait4(child.pid, os.WNOHANG)
        if pid:
            break
        sample()
        time.sleep(SAMPLE_S)
    sample()
    wall = time.monotonic() - t0
    busy1, irq1 = stat_ticks()
    total = (busy1 - busy0) / HZ
    wrk = usage.ru_utime + usage.ru_stime
    srv = pg = 0.0
    kernel = (irq1 - irq0) / HZ
    others = {}
    for p, (comm, first, last) in seen.items():
        d = (last - first) / HZ
        if p == server:
            srv = d
        elif p == me or p == str(child.pid):
            continue
        elif comm == "postgres":
            pg += d
        elif comm == "[kernel]":
            kernel += d
        elif d > 0:
            others[comm] = others.get(comm, 0.0) + d
    other = sum(others.values())
    unattributed = max(0.0, total - srv - wrk - pg - kernel - other)
    top = sorted(others.items(), key=lambda kv: -kv[1])[:3]
    top_text = ",".join(f"{c.replace(' ', '_')}:{v / wall:.2f}" for c, v in top) or "-"
    with open(out_file, "a") as f:
        f.write(
            f"CPU wall_s={wall:.2f} server={srv / wall:.2f} wrk={wrk / wall:.2f} "
            f"postgres={pg / wall:.2f} kernel={kernel / wall:.2f} other={other / wall:.2f} "
            f"unattributed={unattributed / wall:.2f} other_top={top_text}\n"
        )
    sys.exit(os.waitstatus_to_exitcode(status))


if __name__ == "__main__":
    main()
