#!/usr/bin/env python3
"""aptk against its peers, from one peer run: Markdown tables of time ratios.

usage: ratios.py RESULTS_DIR

RESULTS_DIR holds <workload>.jsonl (the peers) and <workload>.toolkit.jsonl (aptk's
side, from bench/peers/run-aptk.sh) of the same run, on the same inputs. A ratio is
aptk's median time over the peer's: below 1 aptk is faster.
"""
import json
import os
import sys


def lines(path):
    if not os.path.exists(path):
        return []
    return [json.loads(l) for l in open(path) if l.startswith("{")]


def fmt(x, digits=3):
    if x is None:
        return "-"
    if abs(x) < 1e-3 and x != 0:
        return f"{x:.2e}"
    return f"{x:.{digits}g}"


def pair(peer, ours, key):
    """(peer record, [aptk records]) in run order: run-aptk.sh writes the same number
    of lines after each peer invocation, so the i-th peer record of a key owns the
    i-th chunk of aptk's records of that key."""
    out = []
    for p in peer:
        same_p = [q for q in peer if key(q) == key(p)]
        same_o = [o for o in ours if key(o) == key(p)]
        if not same_o:
            continue
        chunk = len(same_o) // len(same_p)
        i = next(i for i, q in enumerate(same_p) if q is p)
        out.append((p, same_o[i * chunk:(i + 1) * chunk]))
    return out


def nmf(peer, ours):
    print("| data | aptk solver | aptk s/iter | peer | peer s/iter | ratio | aptk final err | peer final err | "
          "aptk s to the peer's final err | peer s (200 it) | time ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for p, mine in pair(peer, ours, lambda r: (r["m"], r["n"], r["rank"])):
        for o in mine:
            ours_it = (o["median_s"]) / o["iters"]
            solver = {"nmf-hals": "cd", "nmf-mu": "mu"}[o["solver"]]
            v = p["solvers"][solver]["plain"]
            # aptk's trace: (iteration, seconds since the start, relative error)
            reach = next((t for it, t, e in o.get("trace_iter_s_err", []) if e <= v["final_rel_err"]), None)
            ratio = f"**{fmt(reach / v['median_s'])}**" if reach is not None else "not reached"
            print(f"| {p['m']}x{p['n']} r{p['rank']} | {o['solver']} | {fmt(ours_it)} | sklearn NMF({solver}) | "
                  f"{fmt(v['per_iter_s'])} | **{fmt(ours_it / v['per_iter_s'])}** | {fmt(o['final_rel_err'], 5)} | "
                  f"{fmt(v['final_rel_err'], 5)} | {fmt(reach)} | {fmt(v['median_s'])} | {ratio} |")


def svd(peer, ours):
    print("| data | aptk method | aptk s | peer | peer s | ratio | aptk excess err | peer excess err |")
    print("|---|---|---|---|---|---|---|---|")
    for p, mine in pair(peer, ours, lambda r: (r["m"], r["n"], r["k"])):
        for o in mine:
            name = o["method"] + (f" (p={o['oversampling']})" if o["method"] == "svd-randomized" else
                                  f" (q={o['n_iter']})" if o["method"] == "svd-krylov" else "")
            # Both sketching methods (Halko's power iterations, block Krylov) against randomized_svd.
            ref = p["methods"]["randomized" if o["method"] in ("svd-randomized", "svd-krylov") else "arpack"]
            print(f"| {p['m']}x{p['n']} k={p['k']} | {name} | {fmt(o['median_s'])} | {ref['peer']} | "
                  f"{fmt(ref['median_s'])} | **{fmt(o['median_s'] / ref['median_s'])}** | {fmt(o['excess'])} | "
                  f"{fmt(ref['excess'])} |")


def kmeans(peer, ours):
    print("| data | k | std | aptk assign | aptk s/iter | sklearn lloyd s/iter | ratio | iters (aptk, sklearn) | inertia / truth (aptk, sklearn) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for p, mine in pair(peer, ours, lambda r: (r["n"], r["d"], r["k"])):
        ref = p["algorithms"]["lloyd"]
        for o in mine:
            print(f"| {p['n']}x{p['d']} | {p['k']} | {p['std']} | {o['assign']} | {fmt(o['per_iter_s'])} | "
                  f"{fmt(ref['per_iter_s'])} | **{fmt(o['per_iter_s'] / ref['per_iter_s'])}** | "
                  f"{o['n_iter']}, {ref['n_iter']} | {fmt(o['inertia_over_true'], 6)}, {fmt(ref['inertia_over_true'], 6)} |")


def tucker(peer, ours):
    print("| data | aptk variant | aptk s | numpy peer (Gram) | peer s | ratio | aptk rel err | peer rel err |")
    print("|---|---|---|---|---|---|---|---|")
    for p, mine in pair(peer, ours, lambda r: (tuple(r["shape"]), tuple(r["ranks"]))):
        for o in mine:
            for name, v in o["variants"].items():
                ref_name = "hooi" if name.startswith("hooi") else "hosvd"  # sthosvd, hosvd-krylov: the peer's HOSVD
                ref = p["variants"]["gram"][ref_name]
                print(f"| {'x'.join(map(str, p['shape']))} r{p['ranks'][0]} {p['kind']} | {name} | {fmt(v['median_s'])} | "
                      f"{ref_name} | {fmt(ref['median_s'])} | **{fmt(v['median_s'] / ref['median_s'])}** | "
                      f"{fmt(v['rel_err'], 6)} | {fmt(ref['rel_err'], 6)} |")


def rbf(peer, ours):
    print("| data | kernel | aptk fit + eval s | scipy RBFInterpolator s | ratio | aptk RMS err | scipy RMS err |")
    print("|---|---|---|---|---|---|---|")
    for p, mine in pair(peer, ours, lambda r: (r["n"], r["q"], r["dim"], r["neighbors"] or 0)):
        for o in mine:
            for name, v in o["kernels"].items():
                ref = p["kernels"].get(name)
                if not ref:
                    continue
                solve = f"{p['neighbors']} neighbours" if p["neighbors"] else "global"
                print(f"| {p['n']} sites, {p['q']} queries, {p['dim']}D, {solve} | {name} | {fmt(v['fit_plus_eval_s'])} | "
                      f"{fmt(ref['fit_plus_eval_s'])} | **{fmt(v['fit_plus_eval_s'] / ref['fit_plus_eval_s'])}** | "
                      f"{fmt(v['rms_err'])} | {fmt(ref['rms_err'])} |")


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    d = sys.argv[1]
    for name, table in (("nmf", nmf), ("svd", svd), ("kmeans", kmeans), ("tucker", tucker), ("rbf", rbf)):
        peer, ours = lines(os.path.join(d, name + ".jsonl")), lines(os.path.join(d, name + ".toolkit.jsonl"))
        if peer and ours:
            print(f"\n### {name}\n")
            table(peer, ours)


if __name__ == "__main__":
    main()
