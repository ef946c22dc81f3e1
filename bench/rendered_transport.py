#!/usr/bin/python3
"""Dual photography on a transport path-traced by Blender Cycles (an independent renderer),
next to aptk's analytic scene, at the CLI's defaults and at a fixed exposure of 1 s, and the
same Cycles scene seen by an RGB camera (--colour: one transport per channel).

The Cycles transport (scripts/blender/transport.py: one render per projector pixel, a
textured floor and wall, a glossy sphere and a box, shadows and interreflection) is rendered
once into OUTDIR and reused. For each scene and exposure setting it runs
`aptk acquire dual --device sim:SCENE.h5` and prints a Markdown table: the patterns as a
share of brute force, how much of the sensor the floodlit scene used, and the primal, dual
and relighting errors against the rendered truth.

    bench/rendered_transport.py build/cli/aptk [OUTDIR] [--projector 24 --camera 48 --samples 256]
"""
import json, os, subprocess, sys

from cycles_renders import command_line, render

aptk, outdir, size = command_line("bench-results/rendered-transport",
                                  {"--projector": "24", "--camera": "48", "--samples": "256"})
cycles = os.path.join(outdir, f"cycles-p{size['--projector']}-c{size['--camera']}-s{size['--samples']}.h5")
render(cycles, size)
cycles_rgb = cycles.replace("cycles-", "cycles-rgb-")
render(cycles_rgb, size, "--colour")
analytic = os.path.join(outdir, "analytic.h5")
if not os.path.exists(analytic):
    p, c = size["--projector"], size["--camera"]
    subprocess.run([aptk, "dataset", "scene", "--projector", f"{p}x{p}", "--camera", f"{c}x{c}", "-q", "-o", analytic],
                   check=True)

print("| scene | exposure | patterns (% of brute force) | flood's fill of the sensor | primal error | dual error | relighting error |")
print("|---|---|---|---|---|---|---|")
for name, scene in (("Cycles (path-traced)", cycles), ("Cycles, RGB camera", cycles_rgb),
                    ("aptk dataset scene", analytic)):
    for label, flags in (("metered (default)", []), ("fixed 1 s (--exposure-time 1)", ["--exposure-time", "1"])):
        out = os.path.join(outdir, "T.h5")
        r = subprocess.run([aptk, "acquire", "dual", "--device", "sim:" + scene, *flags, "--json", "-q", "--no-pictures",
                            "-o", out], check=True, capture_output=True, text=True)
        j = json.loads(r.stdout)
        print(f"| {name} | {label} | {j['patterns']} ({100 * j['fraction_of_brute_force']:.1f}%) | "
              f"{100 * j['signal_fill']:.1f}% | {100 * j['primal_error_vs_truth']:.2f}% | "
              f"{100 * j['dual_error_vs_truth']:.2f}% | {100 * j['relight_error_vs_truth']:.2f}% |")
