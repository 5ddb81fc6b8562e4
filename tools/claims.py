#!/usr/bin/env python3
"""Fresh-seed claims: runs each configuration the docs quote as one `irsbot sweep` on the
REPORT seeds (never used while the methods were chosen: those were seeds 0..999) and prints one
markdown row per configuration: n, met, the one-sided 95% Clopper–Pearson lower bound (Wilson
beside it), realised energy mean / p5 / p50 / p95, the energy gap, collisions, replans.

Usage: tools/claims.py [--bin target/release/irsbot] [--seeds 1000000..1001000]
                       [--replan-seeds 1000000..1000200] [--only WORLD] [--out-dir DIR]
Each configuration's sweep lines are kept in DIR (default target/claims/) and resumed, so a
second run prints the table without re-running.
"""
import argparse, json, math, os, subprocess, sys

def binom_upper_tail(n, k, p):
    # P(X >= k | n, p), in logs for stability
    if p <= 0.0:
        return 1.0 if k == 0 else 0.0
    if p >= 1.0:
        return 1.0
    lp, lq = math.log(p), math.log1p(-p)
    terms = [math.lgamma(n + 1) - math.lgamma(j + 1) - math.lgamma(n - j + 1) + j * lp + (n - j) * lq
             for j in range(k, n + 1)]
    top = max(terms)
    return math.exp(top) * sum(math.exp(t - top) for t in terms)

def clopper_pearson_lower(k, n, conf=0.95):
    """One-sided: the smallest p with P(X >= k | p) >= alpha."""
    alpha = 1.0 - conf
    if k == 0:
        return 0.0
    if k == n:
        return alpha ** (1.0 / n)
    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if binom_upper_tail(n, k, mid) < alpha:
            lo = mid
        else:
            hi = mid
    return lo

def wilson_lower(k, n, conf=0.95):
    z = 1.6448536269514722  # one-sided 95%
    p = k / n
    d = 1 + z * z / n
    c = p + z * z / (2 * n)
    r = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, (c - r) / d)

def pct(xs, q):
    xs = sorted(xs)
    i = q * (len(xs) - 1)
    lo, hi = math.floor(i), math.ceil(i)
    return xs[lo] + (xs[hi] - xs[lo]) * (i - lo)

WORLDS = {
    "paper": ("worlds/paper.toml", "64", "1.5"),
    "calibrated": ("worlds/paper-calibrated.toml", "64", "2.3"),
}
# (label, flags, replans?)  -- the configurations the README and docs quote.
CONFIGS = [
    ("mean (--qos-confidence off)", ["--qos-confidence", "off"], False),
    ("--qos-confidence 0.95 (default)", [], False),
    ("--qos-confidence 0.95 --replan shortfall", ["--replan", "shortfall"], True),
    ("--qos-confidence 0.95 --replan slot", ["--replan", "slot"], True),
    ("mean, --replan shortfall --replan-confidence 0.95",
     ["--qos-confidence", "off", "--replan", "shortfall", "--replan-confidence", "0.95"], True),
    ("paper planner (--paper)", ["--paper"], False),
    ("paper planner, --qos-confidence 0.95",
     ["--rate-model", "paper", "--starts", "paper", "--energy-model", "paper"], False),
]

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/irsbot")
    ap.add_argument("--seeds", default="1000000..1001000")
    ap.add_argument("--replan-seeds", default="1000000..1000200")
    ap.add_argument("--only")
    ap.add_argument("--config", type=int, action="append", help="index into CONFIGS")
    ap.add_argument("--out-dir", default="target/claims")
    a = ap.parse_args()
    os.makedirs(a.out_dir, exist_ok=True)
    print("| world (M, r_min) | configuration | seeds | met | CP bound | Wilson | realised energy mean (p5 / p50 / p95) J | gap | collisions | replans / ep |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for wname, (wpath, m, r) in WORLDS.items():
        if a.only and a.only != wname:
            continue
        for ci, (label, flags, replans) in enumerate(CONFIGS):
            if a.config and ci not in a.config:
                continue
            seeds = a.replan_seeds if replans else a.seeds
            out = os.path.join(a.out_dir, f"{wname}-{ci}-{seeds}.jsonl")
            cmd = [a.bin, "sweep", wpath, "--irs-elements", m, "--rmin-gbps", r, "--seeds", seeds,
                   "--out", out] + flags
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            rows = [json.loads(l) for l in open(out) if l.strip()]
            n = len(rows)
            met = sum(1 for x in rows if x["qos_met"])
            e = [x["energy_realised_j"] for x in rows if x.get("energy_realised_j") is not None]
            gap = [x["energy_gap_j"] / x["energy_planned_executed_j"] for x in rows
                   if x.get("energy_gap_j") is not None]
            col = sum(x["collisions"] for x in rows)
            rp = sum(x["replans"] for x in rows) / n
            same = " (one trajectory)" if e and max(e) - min(e) < 1e-6 else ""
            energy = (f"{sum(e)/len(e):.1f} ({pct(e,0.05):.1f} / {pct(e,0.5):.1f} / {pct(e,0.95):.1f}){same}"
                      if e else "no episode")
            gaps = f"{100*sum(gap)/len(gap):+.2f}%" if gap else "–"
            print(f"| {wname} ({m}, {r}) | {label} | {seeds} | {met}/{n} | {clopper_pearson_lower(met, n):.4f} | "
                  f"{wilson_lower(met, n):.4f} | {energy} | {gaps} | {col} | {rp:.1f} |", flush=True)

if __name__ == "__main__":
    main()
