#!/usr/bin/env python3
"""Equal-time comparison of integrators against a reference (issue 6's figures).

For each configuration and time budget, renders the scene with `--time` (whole passes
until the budget is spent) `--repeats` times with different seeds, and reports the mean
relMSE against the reference, Monte Carlo efficiency 1/(relMSE·time), samples per pixel
reached and rays per sample. A separate short run with `--time-rays` gives the share of
worker time spent in shadow rays (and in closest-hit queries).

Usage:
  python3 benches/equal_time.py --halfway ./target/release/halfway \\
      --scene scenes/cornell-box/cornell-box.gltf --reference scenes/cornell-box/reference.exr \\
      --width 256 --time 5,20 --repeats 2
With `--mitsuba XML` (a Mitsuba 3 scene of the same glTF: benches/mitsuba_export.py),
Mitsuba's `llvm_ad_rgb` path tracer runs beside them, in the same run: for each budget
at the sample count that a 16-spp calibration run says fills it (Mitsuba has no time
budget), timed without its JIT warm-up (benches/mitsuba_cornell.py), and compared with
the same reference.
Prints a Markdown table. Not a dependency of the renderer: it drives the CLI."""
import argparse, os, re, subprocess, sys, tempfile

CONFIGS = [("pt", "power"), ("bdpt", "paper"), ("bdpt", "power")]


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr}")
    return p.stdout + p.stderr


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--halfway", default="./target/release/halfway")
    ap.add_argument("--scene", required=True)
    ap.add_argument("--reference", required=True)
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument("--time", default="5,20")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--configs", default=",".join(f"{i}/{w}" for i, w in CONFIGS))
    ap.add_argument("--mitsuba", help="Mitsuba 3 scene XML of the same scene")
    a = ap.parse_args()
    configs = [tuple(c.split("/")) for c in a.configs.split(",")]
    budgets = [float(t) for t in a.time.split(",")]
    tmp = tempfile.mkdtemp()
    rows = []
    for integrator, weights in configs:
        base = [a.halfway, "render", a.scene, "--width", str(a.width), "--integrator", integrator,
                "--weights", weights]
        # Where the time goes: one short instrumented run.
        out = run(base + ["-o", os.path.join(tmp, "profile.exr"), "--spp", "4", "--time-rays"])
        m = re.search(r"closest-hit queries ([\d.]+)%.*shadow queries ([\d.]+)%", out)
        closest, shadow = (float(m.group(1)), float(m.group(2))) if m else (float("nan"),) * 2
        for budget in budgets:
            rel, spp, rps, secs = [], [], [], []
            for r in range(a.repeats):
                img = os.path.join(tmp, f"{integrator}_{weights}_{budget}_{r}.exr")
                out = run(base + ["-o", img, "--time", str(budget), "--seed", str(100 + r)])
                m = re.search(r"(\d+) spp in ([\d.]+) s", out)
                spp.append(int(m.group(1)))
                secs.append(float(m.group(2)))
                rps.append(float(re.search(r"([\d.]+) rays per sample", out).group(1)))
                cmp_out = run([a.halfway, "compare", img, a.reference])
                rel.append(float(re.search(r"relMSE ([\d.e+-]+)", cmp_out).group(1)))
            mean = lambda v: sum(v) / len(v)
            rows.append((integrator, weights, budget, mean(secs), mean(spp), mean(rel),
                         1.0 / (mean(rel) * mean(secs)), mean(rps), closest, shadow))
            print(f"{integrator}/{weights} {budget}s: relMSE {mean(rel):.5f}", file=sys.stderr)
    if a.mitsuba:
        rows += mitsuba_rows(a, budgets, tmp)
    print("| integrator | weights | budget (s) | time (s) | spp | relMSE | efficiency 1/(relMSE·s) |"
          " rays/sample | closest-hit share | shadow-ray share |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (i, w, b, s, spp, rel, eff, rps, cl, sh) in rows:
        # Mitsuba counts no rays.
        extra = "— | — | —" if rps != rps else f"{rps:.2f} | {cl:.1f}% | {sh:.1f}%"
        print(f"| {i} | {w} | {b:g} | {s:.2f} | {spp:.0f} | {rel:.5f} | {eff:.2f} | {extra} |")
    print(f"\n(relMSE and time are means over {a.repeats} seeds.)")


def mitsuba_rows(a, budgets, tmp):
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "mitsuba_cornell.py")
    env = dict(os.environ)
    env.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")

    def render(spp, seed, img):
        cmd = [sys.executable, script, "llvm_ad_rgb", str(spp), img, "--scene", a.mitsuba,
               "--res", str(a.width), "--seed", str(seed)]
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        if p.returncode != 0:
            sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr}")
        return float(re.search(r"spp: ([\d.]+) s", p.stdout).group(1))

    per_spp = render(16, 99, os.path.join(tmp, "mitsuba_calibration.exr")) / 16
    rows = []
    for budget in budgets:
        spp = max(1, round(budget / per_spp))
        rel, secs = [], []
        for r in range(a.repeats):
            img = os.path.join(tmp, f"mitsuba_{budget}_{r}.exr")
            secs.append(render(spp, 100 + r, img))
            cmp_out = run([a.halfway, "compare", img, a.reference])
            rel.append(float(re.search(r"relMSE ([\d.e+-]+)", cmp_out).group(1)))
        mean = lambda v: sum(v) / len(v)
        rows.append(("Mitsuba 3 path", "(llvm_ad_rgb)", budget, mean(secs), spp, mean(rel),
                     1.0 / (mean(rel) * mean(secs)), float("nan"), float("nan"), float("nan")))
        print(f"mitsuba {budget}s: relMSE {mean(rel):.5f}", file=sys.stderr)
    return rows


if __name__ == "__main__":
    main()
