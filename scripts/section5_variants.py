#!/usr/bin/env python3
"""The variants of the `walk` gait tried for Section 5's shoulders and step lengths, measured.

    python3 scripts/section5_variants.py variants   # the table of tried variants
    python3 scripts/section5_variants.py d-sweep    # step period and length against D

`variants`: each row is `biped section5 --runs 1` (release build) with the row's `--set`
overrides on top of configs/walk.toml (the `walk` preset, which it runs), so every row reruns at HEAD; the first row is the gait
before the shoulder damping (the walk of the previous docs/section5.md). Columns: the step
period, the per-cycle δq and δq̇ of the right shoulder and of the twist at D = 25 / 50, the
worst relative error of the twelve values against the paper's (peak-to-peak and per cycle),
the mean step length at D = 25 minus that at D = 50, and the fewest steps.

`d-sweep`: `biped walk --config walk --d …` for the walk and for the walk with its shoulders held by a
large damping, the step period, mean step length and per-cycle shoulder range at each D.

Nothing here is on a run's path: it only runs the commands and prints Markdown.
"""
import json, os, subprocess, sys, tempfile

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
BIPED = os.path.join(ROOT, "target", "release", "biped")
PAPER = [[(0.48, 2.04), (0.96, 4.20)], [(0.72, 2.87), (1.62, 6.65)], [(0.70, 2.90), (1.62, 6.34)]]
JOINTS = ["waist", "shoulder_right", "shoulder_left"]

OLD = ["controller.vla.desired_head.speed=0.2356", "controller.vla.gait.posture.twist_kp=119.4",
       "controller.vla.gait.posture.twist_kd=5.057", "controller.vla.gait.arms.on=false"]
NEW_TWIST = ["controller.vla.gait.posture.twist_kp=85", "controller.vla.gait.posture.twist_kd=12.5"]
OLD_TWIST = ["controller.vla.gait.posture.twist_kp=119.4", "controller.vla.gait.posture.twist_kd=5.057"]


def kd(v):
    return ["controller.vla.gait.arms.on=true", "controller.vla.gait.arms.shoulder_kd=%g" % v]


def speed(v):
    return ["controller.vla.desired_head.speed=%g" % v]


VARIANTS = [
    ("previous walk: ψd 0.2356 m/s, twist 119.4 / 5.057, Table 1's shoulders", OLD),
    ("previous, ψd 0.26 m/s", OLD + speed(0.26)),
    ("previous + shoulder damping 0.3", OLD + kd(0.3)),
    ("previous, ψd 0.28 m/s (twist 119.4 / 5.057, no shoulder damping)", OLD + speed(0.28)),
    ("ψd 0.28, twist 119.4 / 5.057, shoulder damping 0.1", speed(0.28) + OLD_TWIST + kd(0.1)),
    ("ψd 0.28, twist 119.4 / 5.057, shoulder damping 0.3", speed(0.28) + OLD_TWIST + kd(0.3)),
    ("ψd 0.28, twist 119.4 / 5.057, shoulder damping 0.5", speed(0.28) + OLD_TWIST + kd(0.5)),
    ("walk without shoulder damping", ["controller.vla.gait.arms.on=false"]),
    ("walk, shoulder damping 0.2", kd(0.2)),
    ("walk, shoulder damping 0.25", kd(0.25)),
    ("**walk** (ψd 0.28, twist 85 / 12.5, shoulder damping 0.3)", []),
    ("walk, shoulder damping 0.5", kd(0.5)),
    ("walk, shoulders held (damping 5)", kd(5.0)),
    ("walk, twist 80 / 12.5", ["controller.vla.gait.posture.twist_kp=80"]),
    ("walk, twist 90 / 12.5", ["controller.vla.gait.posture.twist_kp=90"]),
    ("walk, twist 100 / 12.5", ["controller.vla.gait.posture.twist_kp=100"]),
    ("walk, twist 85 / 10", ["controller.vla.gait.posture.twist_kd=10"]),
    ("walk, twist 85 / 15", ["controller.vla.gait.posture.twist_kd=15"]),
    ("walk, ψd 0.27", speed(0.27)),
    ("walk, ψd 0.285", speed(0.285)),
    ("walk, ψd 0.29", speed(0.29)),
]


def run(cmd):
    r = subprocess.run(["nice", "-n", "10"] + cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("%s failed: %s" % (" ".join(cmd), r.stderr[-500:]))


def section5(sets):
    d = tempfile.mkdtemp()
    cmd = [BIPED, "section5", "--runs", "1", "--out", d]
    for s in sets:
        cmd += ["--set", s]
    run(cmd)
    c = json.load(open(os.path.join(d, "section5_truth.json")))
    subprocess.run(["rm", "-rf", d])
    return c


def f2(x):
    return "—" if x is None else "%.2f" % x


def variants():
    print("| variant | step period [s] | δq11 [rad] | δq̇11 [rad/s] | δq8 [rad] | δq̇8 [rad/s] "
          "| worst \\|e\\| peak-to-peak | worst \\|e\\| per cycle | L25 − L50 [mm] | fewest steps |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print("| paper | ≈ 0.74 | 0.72 / 1.62 | 2.87 / 6.65 | 0.48 / 0.96 | 2.04 / 4.2 | | | > 0 | |")
    for name, sets in VARIANTS:
        c = section5(sets)
        reps = [s["walks"][0]["report"] for s in c["sets"]]
        worst = {False: 0.0, True: 0.0}
        for k, r in enumerate(reps):
            for j, key in enumerate(JOINTS):
                g = r[key]
                for m, (pp, pc) in enumerate([("dq", "dq_cycle"), ("dqd", "dqd_cycle")]):
                    p = PAPER[j][k][m]
                    for cyc, field in [(False, pp), (True, pc)]:
                        v = None if g is None else g[field]
                        e = 9.99 if v is None else abs(v / p - 1)
                        worst[cyc] = max(worst[cyc], e)

        def pair(key, field):
            return " / ".join(f2(r[key] and r[key][field]) for r in reps)

        lengths = [r["step_length_mean_m"] for r in reps]
        dl = "—" if None in lengths else "%+.1f" % (1000 * (lengths[0] - lengths[1]))
        print("| %s | %s | %s | %s | %s | %s | %.0f %% | %.0f %% | %s | %d |" % (
            name, " / ".join(f2(r["step_period_s"]) for r in reps),
            pair("shoulder_right", "dq_cycle"), pair("shoulder_right", "dqd_cycle"),
            pair("waist", "dq_cycle"), pair("waist", "dqd_cycle"),
            100 * worst[False], 100 * worst[True], dl, min(r["steps"] for r in reps)), flush=True)


def d_sweep():
    ds = [0, 12.5, 25, 37.5, 50, 62.5]
    print("| D [N·m] | walk: step period [s] | mean step [m] | δq11 per cycle [rad] "
          "| shoulders held: step period [s] | mean step [m] | δq11 per cycle [rad] |")
    print("|---|---|---|---|---|---|---|")
    rows = {d: [] for d in ds}
    for sets in [[], kd(5.0)]:
        out = tempfile.mkdtemp()
        cmd = [BIPED, "walk", "--config", "walk", "--out", out]
        for d in ds:
            cmd += ["--d", "%g" % d]
        for s in sets:
            cmd += ["--set", s]
        run(cmd)
        for d in ds:
            r = json.load(open(os.path.join(out, "d%g" % d, "report.json")))
            g = r["shoulder_right"]
            rows[d] += ["%.4f" % r["step_period_s"], "%.4f" % r["step_length_mean_m"],
                        f2(g and g["dq_cycle"]) + ("" if r["steps"] >= 100 else " (%d steps)" % r["steps"])]
        subprocess.run(["rm", "-rf", out])
    for d in ds:
        print("| %g | %s |" % (d, " | ".join(rows[d])))


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "variants"
    {"variants": variants, "d-sweep": d_sweep}[what]()
