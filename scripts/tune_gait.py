#!/usr/bin/env python3
"""How the `walk` gait's numbers were searched: CMA-ES (PyPI `cma`) over gait keys, each
candidate walked by `biped section5` (release build) and scored.

    python3 -m venv target/tune && target/tune/bin/pip install cma
    target/tune/bin/python scripts/tune_gait.py PARAMS.json [--runs 2] [--steps 100]
        [--period 0.74] [--sigma 0.05] [--pop 8] [--iters 80] [--section5 1]

PARAMS.json: [[key, low, high, start], ...] with `controller.…` keys (`controller.vla.kp` sets
K_p along the head's x; y, z stay 10⁴) or `body:NAME` for `biped identify`'s body parameters.
Score (lower is better), per D: 2 × (steps short of --steps + switches that did not land
ahead, summed over the runs); 100 × the step period's relative distance from --period beyond
5 %; 10 × |q8| beyond 0.9 rad; 5 × a shoulder's peak-to-peak beyond 2.5 rad; with --section5 1,
3 × Σ max(0, e − 0.2) + 2 × mean(e) over the relative errors e of the twelve Section 5 values
(peak-to-peak and per cycle), and 300 × how far the mean step at D = 25 falls short of D = 50's
+ 5 mm. The search is not part of any run: it only proposes numbers, which then go into
configs/walk.toml by hand and are measured by the commands in docs/section5.md.
"""
import argparse, json, os, subprocess, tempfile

import cma

PAPER = [[(0.48, 2.04), (0.96, 4.20)], [(0.72, 2.87), (1.62, 6.65)], [(0.70, 2.90), (1.62, 6.34)]]
BIPED = os.path.join(os.path.dirname(__file__), "..", "target", "release", "biped")


def assignments(params, x):
    out = []
    for (k, lo, hi, _), u in zip(params, x):
        v = lo + min(1.0, max(0.0, u)) * (hi - lo)
        out.append("controller.vla.kp=[%g,10000.0,10000.0]" % v if k == "controller.vla.kp" else "%s=%g" % (k, v))
    return out


def score(a, params, x):
    d = tempfile.mkdtemp()
    cmd = ["nice", "-n", "10", BIPED, "section5", "--runs", str(a.runs), "--out", d]
    for s in assignments(params, x) + ["run.steps=%d" % a.steps]:
        cmd += ["--body", s[5:]] if s.startswith("body:") else ["--set", s]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        return 1e4, "error: " + r.stderr[-200:]
    c = json.load(open(os.path.join(d, "section5_truth.json")))
    subprocess.run(["rm", "-rf", d])
    f, info = 0.0, []
    for k, s in enumerate(c["sets"]):
        w, r = s["walks"][0], s["walks"][0]["report"]
        f += 2 * sum(a.steps - x["report"]["steps"] + x["report"]["switches"] - x["report"]["steps"] for x in s["walks"])
        t = r["step_period_s"] or 0.0
        f += 100 * max(0.0, abs(t / a.period - 1) - 0.05) if r["steps"] >= 15 else 30
        f += 10 * max(0.0, w["q8_max_abs"] - 0.9)
        e = []
        for j, key in enumerate(["waist", "shoulder_right", "shoulder_left"]):
            g = r[key]
            if key != "waist" and g is not None:
                f += 5 * max(0.0, g["dq"] - 2.5)
            for m, (pp, pc) in enumerate([("dq", "dq_cycle"), ("dqd", "dqd_cycle")]):
                p = PAPER[j][k][m]
                e += [3, 3] if g is None or g[pc] is None else [abs(g[pp] / p - 1), abs(g[pc] / p - 1)]
        if a.section5:
            f += 3 * sum(max(0.0, v - 0.2) for v in e) + 2 * sum(e) / len(e)
        info.append("D = %g: %d steps, T %.3f s, |q8| %.2f, worst e %.2f" % (s["d"], r["steps"], t, w["q8_max_abs"], max(e)))
    if a.section5:
        lengths = [s["step_length_mean"] or 0.0 for s in c["sets"]]
        f += 300 * max(0.0, lengths[1] - lengths[0] + 0.005)
    return f, "; ".join(info)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("params")
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--period", type=float, default=0.74)
    ap.add_argument("--sigma", type=float, default=0.05)
    ap.add_argument("--pop", type=int, default=8)
    ap.add_argument("--iters", type=int, default=80)
    ap.add_argument("--section5", type=int, default=1)
    a = ap.parse_args()
    params = json.load(open(a.params))
    x0 = [(p[3] - p[1]) / (p[2] - p[1]) for p in params]
    es = cma.CMAEvolutionStrategy(x0, a.sigma, {"bounds": [0, 1], "popsize": a.pop, "maxiter": a.iters, "verbose": -9, "seed": 1})
    best = (float("inf"), x0)
    while not es.stop():
        xs = es.ask()
        fs = []
        for x in xs:
            f, info = score(a, params, x)
            fs.append(f)
            if f < best[0]:
                best = (f, list(x))
                print("%.3f %s\n  %s" % (f, info, " ".join(assignments(params, x))), flush=True)
        es.tell(xs, fs)
    print("best %.3f\n  %s" % (best[0], " ".join(assignments(params, best[1]))))


if __name__ == "__main__":
    main()
