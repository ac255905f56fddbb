#!/usr/bin/env python3
"""Equal-time comparison of integrators against a reference (BENCHMARKS.md's equal-time figures).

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
the same reference. Runs are interleaved: each repeat of a budget renders every
configuration, then Mitsuba, so that a slow spell of the machine falls on all alike.
With `--cycles BLENDER --cycles-reference EXR`, Blender's Cycles renders the glTF itself
the same way (benches/cycles_share.py; calibrated sample counts, the render call timed).
Its Principled BSDF is not glTF's BRDF, so its images converge to a slightly different
answer: its relMSE is measured against its own converged render (EXR), which makes its
efficiency a measure of its noise per second, as everyone else's is against theirs.
Prints a Markdown table. Not a dependency of the renderer: it drives the CLI."""
import argparse, os, re, subprocess, sys, tempfile

from blender_env import blender_env, cycles_command

CONFIGS = [("pt", "power"), ("bdpt", "paper"), ("bdpt", "power")]


def run(cmd, env=None):
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{p.stdout[-2000:]}{p.stderr}")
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
    ap.add_argument("--cycles", metavar="BLENDER", help="Blender binary (Debian's blender 3.4)")
    ap.add_argument("--cycles-reference", help="Cycles' own converged render of the scene (EXR)")
    a = ap.parse_args()
    configs = [tuple(c.split("/")) for c in a.configs.split(",")]
    budgets = [float(t) for t in a.time.split(",")]
    tmp = tempfile.mkdtemp()
    # Where the time goes: one short instrumented run per configuration.
    shares = {}
    for integrator, weights in configs:
        out = run(halfway_cmd(a, integrator, weights)
                  + ["-o", os.path.join(tmp, "profile.exr"), "--spp", "4", "--time-rays"])
        m = re.search(r"closest-hit queries ([\d.]+)%.*shadow queries ([\d.]+)%", out)
        shares[(integrator, weights)] = (float(m.group(1)), float(m.group(2))) if m else (float("nan"),) * 2
    mitsuba = Mitsuba(a, tmp) if a.mitsuba else None
    if a.cycles and not a.cycles_reference:
        sys.exit("--cycles needs --cycles-reference: Cycles' own converged render")
    cycles = Cycles(a, tmp) if a.cycles else None
    # Interleaved: each repeat of a budget runs every configuration (and Mitsuba) in
    # turn, so that a slow spell of a shared machine falls on all of them alike.
    results = {}
    for budget in budgets:
        for r in range(a.repeats):
            for integrator, weights in configs:
                img = os.path.join(tmp, f"{integrator}_{weights}_{budget}_{r}.exr")
                out = run(halfway_cmd(a, integrator, weights)
                          + ["-o", img, "--time", str(budget), "--seed", str(100 + r)])
                m = re.search(r"(\d+) spp in ([\d.]+) s", out)
                rps = float(re.search(r"([\d.]+) rays per sample", out).group(1))
                results.setdefault((integrator, weights, budget), []).append(
                    (float(m.group(2)), int(m.group(1)), relmse(a, img), rps))
            if mitsuba:
                img = os.path.join(tmp, f"mitsuba_{budget}_{r}.exr")
                secs, spp = mitsuba.render(budget, 100 + r, img)
                results.setdefault(("mitsuba", "", budget), []).append(
                    (secs, spp, relmse(a, img), float("nan")))
            if cycles:
                img = os.path.join(tmp, f"cycles_{budget}_{r}.exr")
                secs, spp = cycles.render(budget, 100 + r, img)
                results.setdefault(("cycles", "", budget), []).append(
                    (secs, spp, relmse(a, img, a.cycles_reference), float("nan")))
    mean = lambda v: sum(v) / len(v)
    rows = []
    keys = (list(configs) + ([("mitsuba", "")] if mitsuba else [])
            + ([("cycles", "")] if cycles else []))
    names = {"mitsuba": ("Mitsuba 3 path", "(llvm_ad_rgb)"),
             "cycles": ("Cycles path", "(Blender 3.4; own reference)")}
    for integrator, weights in keys:
        for budget in budgets:
            res = results[(integrator, weights, budget)]
            secs, spp, rel, rps = (mean([x[k] for x in res]) for k in range(4))
            cl, sh = shares.get((integrator, weights), (float("nan"),) * 2)
            label = names.get(integrator, (integrator, weights))
            rows.append((*label, budget, secs, spp, rel, 1.0 / (rel * secs), rps, cl, sh))
            print(f"{label[0]}/{label[1]} {budget}s: relMSE {rel:.5f}", file=sys.stderr)
    print("| integrator | weights | budget (s) | time (s) | spp | relMSE | efficiency 1/(relMSE·s) |"
          " rays/sample | closest-hit share | shadow-ray share |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (i, w, b, s, spp, rel, eff, rps, cl, sh) in rows:
        # Mitsuba and Cycles count no rays here.
        extra = "— | — | —" if rps != rps else f"{rps:.2f} | {cl:.1f}% | {sh:.1f}%"
        print(f"| {i} | {w} | {b:g} | {s:.2f} | {spp:.0f} | {rel:.5f} | {eff:.2f} | {extra} |")
    print(f"\n(relMSE and time are means over {a.repeats} seeds.)")


def halfway_cmd(a, integrator, weights):
    return [a.halfway, "render", a.scene, "--width", str(a.width), "--integrator", integrator,
            "--weights", weights]


def relmse(a, img, reference=None):
    out = run([a.halfway, "compare", img, reference or a.reference])
    return float(re.search(r"relMSE ([\d.e+-]+)", out).group(1))


class Calibrated:
    """Another renderer, which has no time budget of its own: each budget is rendered at
    the sample count that a 16-spp calibration run says fills it. A subclass gives the
    command (`_cmd`), its environment (`env`) and where its output says the time
    (`TIME`)."""

    def __init__(self, a, tmp, name):
        self.a = a
        self.per_spp = self._run(16, 99, os.path.join(tmp, f"{name}_calibration.exr")) / 16

    def _run(self, spp, seed, img):
        return float(re.search(self.TIME, run(self._cmd(spp, seed, img), self.env)).group(1))

    def render(self, budget, seed, img):
        spp = max(1, round(budget / self.per_spp))
        return self._run(spp, seed, img), spp


class Mitsuba(Calibrated):
    """Mitsuba 3's path tracer on the same scene (benches/mitsuba_cornell.py), timed
    without its JIT warm-up."""
    TIME = r"spp: ([\d.]+) s"

    def __init__(self, a, tmp):
        self.script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "mitsuba_cornell.py")
        self.env = dict(os.environ)
        self.env.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")
        super().__init__(a, tmp, "mitsuba")

    def _cmd(self, spp, seed, img):
        return [sys.executable, self.script, "llvm_ad_rgb", str(spp), img, "--scene", self.a.mitsuba,
                "--res", str(self.a.width), "--seed", str(seed)]


class Cycles(Calibrated):
    """Blender's Cycles on the glTF itself (benches/cycles_share.py); the time is that of
    Blender's render call, start-up and import left out."""
    TIME = r"seconds=([\d.]+)"

    def __init__(self, a, tmp):
        self.env = blender_env()
        super().__init__(a, tmp, "cycles")

    def _cmd(self, spp, seed, img):
        return cycles_command(self.a.cycles, self.a.scene, self.a.width, spp, img, seed)


if __name__ == "__main__":
    main()
