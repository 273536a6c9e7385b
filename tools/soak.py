#!/usr/bin/env python3
"""Soak run of the daemons; started by tools/soak.sh, which builds them.

A simulator at a pace factor and a detector (with --baseline and --alarm-log) under an
iceoryx2 prefix of their own, a `gearctl record` and a `gearctl alarms --follow`
attached, a scenario that injects a crack, clears and acknowledges it, and steps the
speed away and back, in a fixed cycle; every --kill-every-s seconds one daemon (the
simulator and the detector in turn) is SIGKILLed and restarted. At the end everything
is stopped with SIGTERM and the figures are printed: frames published and received,
gaps, alarms raised against those the scenario should cause (and false ones), restarts
survived, peak and final resident memory of both daemons, their file descriptors, and
the prefix's files in /dev/shm before, during and after.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

BIN = "target/release"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--pace", default="4", help="the simulator's pace factor")
    ap.add_argument("--kill-every-s", type=float, default=60.0)
    ap.add_argument("--cycle-s", type=float, default=30.0, help="one scenario cycle (wall s)")
    a = ap.parse_args()

    px = f"gwsoak{os.getpid()}_"
    d = tempfile.mkdtemp(prefix="gearwatch-soak-")
    alarms, base = os.path.join(d, "alarms.jsonl"), os.path.join(d, "baseline.json")
    env = dict(os.environ, GEARWATCH_IOX_PREFIX=px)
    shm = lambda: sorted(f for f in os.listdir("/dev/shm") if f.startswith(px))
    shm_before = len(shm())

    def spawn(args, out=subprocess.DEVNULL, log=None):
        err = open(os.path.join(d, log), "a") if log else subprocess.DEVNULL
        return subprocess.Popen([f"{BIN}/{args[0]}"] + args[1:], env=env, stdout=out, stderr=err)

    sim_args = ["gearwatch-sim", "--machine", "soak", "--pace", a.pace]
    det_args = ["gearwatch-detect", "--machine", "soak", "--alarm-log", alarms, "--baseline", base]
    procs = {"sim": spawn(sim_args, log="sim.log"), "det": spawn(det_args, log="det.log")}
    follow = spawn(["gearctl", "alarms", "--machine", "soak", "--follow", "--json"],
                   out=open(os.path.join(d, "follow.jsonl"), "w"), log="follow.log")
    record = spawn(["gearctl", "record", "--machine", "soak", "--seconds", "1e9",
                    "--csv", "/dev/null", "--timeout-s", "30"], log="record.log")

    def stop_all(*_):
        """SIGTERM to the soak (CI ending early): its daemons go with it."""
        for p in [follow, record, *procs.values()]:
            if p.poll() is None:
                p.kill()
                p.wait()
        for f in shm():
            try:
                os.remove(os.path.join("/dev/shm", f))
            except OSError:
                pass
        sys.exit(1)

    signal.signal(signal.SIGTERM, stop_all)

    def status():
        r = subprocess.run([f"{BIN}/gearctl", "status", "--machine", "soak", "--json",
                            "--timeout-s", "2"], env=env, capture_output=True, text=True)
        try:
            return json.loads(r.stdout)
        except ValueError:
            return {}

    def ctl(*args):
        subprocess.run([f"{BIN}/gearctl", *args, "--machine", "soak"], env=env,
                       capture_output=True, timeout=30)

    def rss_kib(p):
        try:
            with open(f"/proc/{p.pid}/status") as f:
                for line in f:
                    if line.startswith("VmRSS:"):
                        return int(line.split()[1])
        except OSError:
            pass
        return 0

    def fds(p):
        try:
            return len(os.listdir(f"/proc/{p.pid}/fd"))
        except OSError:
            return 0

    # Totals over the incarnations: the last figures seen of each.
    totals = {"published": 0, "processed": 0, "lost": 0}
    last = {"published": 0, "processed": 0, "lost": 0}
    peak = {"sim": 0, "det": 0}
    fds_first = {}
    restarts = {"sim": 0, "det": 0}
    expected = hits = false_alarms = uncleared = 0
    shm_peak = 0

    def sample():
        nonlocal shm_peak
        s = status()
        if s.get("ok"):
            last["published"] = s.get("frames_published", 0)
        det = s.get("detector") or {}
        if det:
            last["processed"] = det.get("frames_processed", 0)
            last["lost"] = det.get("frames_lost", 0)
        for k, p in procs.items():
            peak[k] = max(peak[k], rss_kib(p))
            fds_first.setdefault(k, fds(p))
        shm_peak = max(shm_peak, len(shm()))
        return s

    def alarm_lines():
        """State changes into ALERT or DANGER in the alarm log so far."""
        n = 0
        try:
            with open(alarms) as f:
                for line in f:
                    v = json.loads(line)
                    n += v.get("event") == "state_change" and v.get("state") in ("ALERT", "DANGER")
        except (OSError, ValueError):
            pass
        return n

    def det_state():
        return (sample().get("detector") or {}).get("state")

    def wait(secs):
        t_end = time.time() + secs
        while time.time() < t_end:
            sample()
            time.sleep(min(1.0, max(0.0, t_end - time.time())))

    t_stop = time.time() + a.minutes * 60
    next_kill = time.time() + a.kill_every_s
    turn = "sim"
    # Learning first (not counted).
    while det_state() != "OK" and time.time() < t_stop:
        time.sleep(1)
    c = a.cycle_s
    while time.time() < t_stop:
        # A crack, injected once the detector judges again (after a restart or a step it
        # relearns or restores a baseline). A crack injected while it learns would be
        # learnt into the baseline: a real detector cannot know, the scenario can. An
        # alarm is due if the detector was judging when the crack came.
        t_j = time.time() + 120
        while det_state() != "OK" and time.time() < min(t_j, t_stop):
            time.sleep(0.5)
        judging = det_state() == "OK"
        ctl("inject", "--depth-mm", "2.0")
        wait(0.4 * c)
        st = det_state()
        if judging:
            expected += 1
            hits += st in ("ALERT", "DANGER")
        ctl("inject", "--clear")
        # Acknowledged until the alarm clears (its averages hold the crack a while).
        t_ok = time.time() + 0.3 * c
        while det_state() not in ("OK", None) and time.time() < t_ok:
            ctl("ack")
            time.sleep(0.5)
        uncleared += det_state() not in ("OK", None)
        # Healthy operating-point steps: re-learning (NOT_OK), never an alarm. A false
        # alarm is a new ALERT/DANGER line in the log meanwhile.
        before = alarm_lines()
        ctl("inject", "--speed-rpm", "1100")
        wait(0.2 * c)
        ctl("inject", "--speed-rpm", "1000")
        wait(0.2 * c)
        false_alarms += alarm_lines() - before
        if time.time() >= next_kill:
            p = procs[turn]
            for k in last:
                if (k == "published") == (turn == "sim"):
                    totals[k] += last[k]
                    last[k] = 0
            p.send_signal(signal.SIGKILL)
            p.wait()
            time.sleep(1)
            procs[turn] = spawn(sim_args if turn == "sim" else det_args,
                                log=f"{turn}.log")
            restarts[turn] += 1
            turn = "det" if turn == "sim" else "sim"
            next_kill = time.time() + a.kill_every_s
            # Back to judging (the detector restores its baseline) before the next cycle.
            t_back = time.time() + 120
            while det_state() != "OK" and time.time() < t_back:
                time.sleep(1)

    s = sample()
    final = {k: rss_kib(p) for k, p in procs.items()}
    fds_last = {k: fds(p) for k, p in procs.items()}
    shm_running = len(shm())
    for k in last:
        totals[k] += last[k]
    for p in [follow, record, *procs.values()]:
        p.send_signal(signal.SIGTERM)
    exits = {}
    for k, p in [("follow", follow), ("record", record), *procs.items()]:
        try:
            exits[k] = p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            exits[k] = "killed after 10 s"
    left = shm()
    lines = []
    with open(alarms) as f:
        for line in f:
            lines.append(json.loads(line))  # a torn line would raise here
    raised = sum(1 for v in lines if v.get("state") in ("ALERT", "DANGER"))
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo")
                if l.startswith("model name")), "?")

    print(f"soak: {a.minutes} min on {cpu}, pace {a.pace}, a kill every {a.kill_every_s:.0f} s, "
          f"a scenario cycle every {c:.0f} s; files in {d}")
    # Each incarnation's counts as of its last status reply: up to a second of frames
    # before each kill is not counted, on either side.
    print(f"  frames published {totals['published']}, processed by the detector "
          f"{totals['processed']} (each as of the daemon's last status reply before each "
          f"kill), reported lost (gaps) {totals['lost']}")
    print(f"  crack injections while judging {expected}, alarmed {hits}; false alarms on "
          f"healthy steps {false_alarms}; alarms still raised {0.3 * c:.0f} s after the crack "
          f"was cleared and acknowledged {uncleared}; ALERT/DANGER lines in the log {raised} "
          f"(of {len(lines)} lines, all whole JSON)")
    print(f"  restarts survived: simulator {restarts['sim']}, detector {restarts['det']}")
    for k, name in [("sim", "simulator"), ("det", "detector")]:
        print(f"  {name}: RSS peak {peak[k]} KiB, final {final[k]} KiB; fds "
              f"{fds_first.get(k, 0)} at start, {fds_last[k]} at the end; exit {exits[k]}")
    print(f"  /dev/shm files of the prefix: {shm_before} before, {shm_peak} at most while "
          f"running, {shm_running} at the end of the run, {len(left)} after everything stopped"
          + (f": {left}" if left else ""))
    # iceoryx2 keeps one persistent node counter per prefix (its *.global_mgmt segment)
    # by design; this run's prefix is its own, so the counter goes with it.
    for f in left:
        if f.endswith(".global_mgmt"):
            os.remove(os.path.join("/dev/shm", f))
    bad = [f for f in left if not f.endswith(".global_mgmt")]
    ok = (not bad and hits == expected and false_alarms == 0 and uncleared == 0
          and s.get("ok"))
    print("soak: " + ("passed" if ok else "FAILED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
