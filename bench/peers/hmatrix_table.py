"""Tables of bench/peers/hmatrix_vs_h2lib.sh's JSON lines (aptk against H2Lib, one core).
The ratios are aptk's over H2Lib's coarsened ACA (its best H-matrix) in the same run, and for
aptk's H² rows over H2Lib's H² matrix."""
import json
import sys


def load(path):
    return [json.loads(line) for line in open(path) if line.strip().startswith("{")]


def fmt(v, digits=3):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def construction(rows):
    print("| n | kernel | library, variant | eps | setup s | storage MiB | matvec ms | A^T x ms | max error | "
          "peak MiB after setup | setup / H2Lib's | storage / H2Lib's | matvec / H2Lib's | matvec / streaming the storage once |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n in sorted({r["n"] for r in rows if "matvec_ms" in r}):
        for k in ("cauchy", "exp"):
            group = [r for r in rows if r.get("n") == n and r.get("kernel") == k and "matvec_ms" in r]
            coarse = next((r for r in group if r["lib"] == "h2lib" and r["variant"] == "aca+svd+coarsen"), None)
            h2 = next((r for r in group if r["lib"] == "h2lib" and r["variant"] == "h2"), None)
            for r in group:
                ref = h2 if r["variant"].endswith("+h2") else coarse
                name = f"{r['lib']} {r['variant']}" + (" (at H2Lib's error)" if r.get("matched") else "")
                ratio = lambda key: fmt(r[key] / ref[key], 2) if ref and r["lib"] == "aptk" else ""
                print(f"| {n} | {k} | {name} | {fmt(r.get('h2_eps') or r['eps'])} | {fmt(r['setup_s'])} | {fmt(r['storage_mib'], 4)} | "
                      f"{fmt(r['matvec_ms'])} | {fmt(r['matvec_t_ms'])} | {fmt(r['err_max'])} | {fmt(r['rss_setup_mib'], 4)} | "
                      f"{ratio('setup_s')} | {ratio('storage_mib')} | {ratio('matvec_ms')} | {fmt(r.get('matvec_over_stream'), 2) if 'matvec_over_stream' in r else ''} |")


def h2(rows):
    """aptk's H² rows against H2Lib's H² (interpolation, recompressed), with the storage split."""
    print("| n | kernel | library, variant | eps (H; H²) | setup s | storage MiB | near field MiB | bases and couplings MiB | "
          "matvec ms | A^T x ms | max error | peak MiB after setup | setup / H2Lib's | storage / H2Lib's | matvec / H2Lib's | "
          "A^T x / H2Lib's |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n in sorted({r["n"] for r in rows if "matvec_ms" in r}):
        for k in ("cauchy", "exp"):
            group = [r for r in rows if r.get("n") == n and r.get("kernel") == k and "matvec_ms" in r]
            ref = next((r for r in group if r["lib"] == "h2lib" and r["variant"] == "h2"), None)
            ours = [r for r in group if r["variant"].endswith("+h2")]
            for r in ([ref] if ref else []) + ours:
                a = r["lib"] == "aptk"
                name = ("aptk H² of its aca+ H-matrix" + (" (at H2Lib's error)" if r.get("matched") else "")) if a \
                    else "h2lib h2 (interpolation m = 7, recompressed)"
                eps = f"{fmt(r['eps'])}; {fmt(r['h2_eps'])}" if a else fmt(r["eps"])
                ratio = lambda key: fmt(r[key] / ref[key], 2) if a and ref else ""
                print(f"| {n} | {k} | {name} | {eps} | {fmt(r['setup_s'])} | {fmt(r['storage_mib'], 4)} | "
                      f"{fmt(r['near_mib'], 4)} | {fmt(r['storage_mib'] - r['near_mib'])} | {fmt(r['matvec_ms'])} | "
                      f"{fmt(r['matvec_t_ms'])} | {fmt(r['err_max'])} | {fmt(float(r['rss_setup_mib']), 4)} | "
                      f"{ratio('setup_s')} | {ratio('storage_mib')} | {ratio('matvec_ms')} | {ratio('matvec_t_ms')} |")


def factorizations(rows):
    print("| n | solver | eps_lu | library | factor s | factor MiB | solve ms | GMRES iterations | relative residual | log det |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "kind" not in r or r["kind"] == "product":
            continue
        mib = r.get("factor_lower_mib") if r["kind"] == "cholesky" and r["lib"] == "h2lib" else r.get("factor_mib")
        solve = r.get("solve_ms") if "solve_ms" in r else (1e3 * (r["solve_s"] - r["factor_s"]) if "solve_s" in r else None)
        note = r.get("error", "")
        print(f"| {r['n']} | {r['kind']} | {fmt(r['eps_lu'])} | {r['lib']} | {fmt(r.get('factor_s'))} | {fmt(mib)} | "
              f"{fmt(solve)} | {fmt(r.get('iterations'))} | {fmt(r.get('rel_residual'))}{(' (' + note + ')') if note else ''} | "
              f"{fmt(r.get('logdet'), 10)} |")


def products(rows):
    print("| n | eps | library | product s | product MiB | error of P x against H (H x) | time / H2Lib's |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if r.get("kind") != "product":
            continue
        peer = next((p for p in rows if p.get("kind") == "product" and p["lib"] == "h2lib" and p["n"] == r["n"]
                     and p["eps_lu"] == r["eps_lu"]), None)
        ratio = fmt(r["product_s"] / peer["product_s"], 2) if peer and r["lib"] == "aptk" else ""
        print(f"| {r['n']} | {fmt(r['eps_lu'])} | {r['lib']} | {fmt(r['product_s'])} | {fmt(r['product_mib'])} | "
              f"{fmt(r['product_error'])} | {ratio} |")


if __name__ == "__main__":
    rows = load(sys.argv[1])
    construction(rows)
    print()
    h2(rows)
    print()
    factorizations(rows)
    print()
    products(rows)
