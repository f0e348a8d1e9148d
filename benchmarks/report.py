"""Turn the studies' JSON (``benchmarks/out/*.json``) into the report, its plots and the front.

    .venv/bin/python benchmarks/report.py [--out-dir benchmarks/out] [--docs docs/benchmarks]
                                          [--front-only] [--renderman-only]

Writes ``<docs>/report.md``, ``<docs>/*.png`` and ``<docs>/front.json`` (the
measured front that ``terrain_model/quality.py`` reads). bpy-free.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import ROOT, load_package, machine  # noqa: E402

STUDIES = ("samples", "octaves", "mesh", "layering", "scaling", "quality")
ORDER = ("ruapehu", "desert", "mountains", "antarctica", "mountains_ii", "default")


def load(out_dir: pathlib.Path) -> dict:
    data = {}
    for s in STUDIES:
        p = out_dir / f"{s}.json"
        if p.is_file():
            data[s] = json.loads(p.read_text())
    run = out_dir / "run.json"
    if run.is_file():
        data["run"] = json.loads(run.read_text())
    return data


def presets_of(study: dict) -> list:
    have = list(study.get("presets", {}))
    return [p for p in ORDER if p in have] + [p for p in have if p not in ORDER]


def cfg(p) -> str:
    return (f"{p['samples']} spp" + (" +adaptive" if p["adaptive"] else "")
            + (" +denoise" if p["denoise"] else ""))


def f3(x, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}f}"


def fmt_caps(caps) -> str:
    """Per layer "c<colour octaves>·b<bump octaves>" (colour: the largest of its turbulences)."""
    return ", ".join(f"c{max(c) if c else 0}·b{b}" for c, b in caps)


def ms(x):
    return "–" if x is None or not math.isfinite(x) else f"{x * 1e3:.1f}"


# ---------------------------------------------------------------------------
# front.json
# ---------------------------------------------------------------------------

def build_front(data: dict) -> dict:
    samples = data.get("samples", {})
    octaves = data.get("octaves", {}).get("presets", {})
    mesh = data.get("mesh", {}).get("presets", {})
    front = {"schema": 1, "machine": samples.get("machine", machine()),
             "created": datetime.date.today().isoformat(),
             "resolution": samples.get("resolution"), "clock": samples.get("clock", "cpu"),
             "units": "RMSE of the sRGB display image (0..1) against a converged render; "
                      "seconds: CPU seconds of the render (+ mesh set-up)",
             "adaptive_threshold": samples.get("adaptive_threshold"),
             "reference_samples": None, "default_preset": None, "presets": {}}
    for name in presets_of(samples):
        sp = samples["presets"][name]
        front["reference_samples"] = sp["reference"]["samples"]
        entry = {"preset_sha256": sp.get("preset_sha256"),
                 "samples": [{k: p[k] for k in ("samples", "adaptive", "denoise", "rmse",
                                                 "seconds", "pareto")} for p in sp["points"]]}
        if name in octaves:
            oc = octaves[name]
            opts = []
            for key, v in oc["variants"].items():
                if key == "full" or key.startswith("k") or key == oc["footprint"]["key"]:
                    option = ("footprint" if key == oc["footprint"]["key"] and key != "full"
                              and not key.startswith("k") else key)
                    opts.append({"option": option, "max_colour_octaves": v["max_colour_octaves"],
                                 "max_bump_octaves": v["max_bump_octaves"], "rmse": v["rmse"],
                                 "time_ratio": v["time_ratio"]})
            if oc["footprint"]["key"].startswith("k") or oc["footprint"]["key"] == "full":
                v = oc["variants"][oc["footprint"]["key"]]
                opts.append({"option": "footprint", "max_colour_octaves": None,
                             "max_bump_octaves": None, "rmse": v["rmse"],
                             "time_ratio": v["time_ratio"], "same_as": oc["footprint"]["key"]})
            entry["octaves"] = opts
            entry["footprint_m"] = oc["footprint"]["footprint_m"]
        if name in mesh:
            me = mesh[name]
            entry["mesh"] = [{"decimate": r["decimate"], "rmse": r["image_rmse"],
                              "setup_seconds": r["setup_seconds"],
                              "height_rms_m": r["samples_rms_m"]}
                             for r in sorted(me["rows"], key=lambda r: r["decimate"])
                             if r["level"] == me["own_level"]]
        else:
            entry["mesh"] = [{"decimate": 1, "rmse": 0.0,
                              "setup_seconds": sp["build_seconds"] + sp["sync_seconds"]}]
        front["presets"][name] = entry
    if front["presets"]:
        front["default_preset"] = "mountains" if "mountains" in front["presets"] else \
            next(iter(front["presets"]))
    return front


# ---------------------------------------------------------------------------
# plots
# ---------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _grid(n):
    cols = 3 if n > 4 else max(1, min(n, 2))
    rows = math.ceil(n / cols)
    return rows, cols


MARK = {(False, False): ("o", "plain"), (True, False): ("s", "adaptive"),
        (False, True): ("^", "denoise"), (True, True): ("D", "adaptive+denoise")}


def plot_samples(study, path):
    plt = _plt()
    names = presets_of(study)
    rows, cols = _grid(len(names))
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.0 * rows), squeeze=False)
    spps = study["spp"]
    cmap = plt.get_cmap("viridis")
    for ax, name in zip(axes.flat, names):
        pts = study["presets"][name]["points"]
        for p in pts:
            m, _ = MARK[(p["adaptive"], p["denoise"])]
            c = cmap(spps.index(p["samples"]) / max(len(spps) - 1, 1))
            ax.scatter(p["seconds"], p["rmse"], marker=m, color=c, s=36, zorder=3,
                       edgecolors="k" if p["pareto"] else "none", linewidths=0.8)
        fr = sorted((p for p in pts if p["pareto"]), key=lambda p: p["seconds"])
        ax.plot([p["seconds"] for p in fr], [p["rmse"] for p in fr], "-", color="crimson",
                lw=1.2, zorder=2, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{name} ({study['presets'][name]['layers']} layers)")
        ax.set_xlabel(f"render seconds ({study.get('clock', 'cpu')})")
        ax.set_ylabel("RMSE vs reference (sRGB 0..1)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    handles = [plt.Line2D([], [], marker=m, ls="", color="grey", label=lab)
               for m, lab in MARK.values()]
    handles += [plt.Line2D([], [], marker="o", ls="", color=cmap(i / max(len(spps) - 1, 1)),
                           label=f"{s} spp") for i, s in enumerate(spps)]
    handles.append(plt.Line2D([], [], color="crimson", label="Pareto front (black edge)"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 6), fontsize=8)
    res = study["resolution"]
    fig.suptitle(f"Samples against error against time, {res[0]}×{res[1]} px, reference "
                 f"{study['presets'][names[0]]['reference']['samples']} spp")
    fig.tight_layout(rect=(0, 0.07, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_octaves(study, path):
    plt = _plt()
    names = presets_of(study)
    rows, cols = _grid(len(names))
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.0 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        oc = study["presets"][name]
        v = oc["variants"]
        ks = sorted(oc["joint"], key=int)
        xs = [v[oc["joint"][k]]["time_ratio"] for k in ks] + [1.0]
        ys = [max(v[oc["joint"][k]]["rmse"], 1e-5) for k in ks] + [1e-5]
        ax.plot(xs, ys, "o-", color="tab:blue", label="colour+bump capped at k")
        for k, x, y in zip(ks, xs, ys):
            ax.annotate(f"k{k}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        fp = v[oc["footprint"]["key"]]
        ax.scatter([fp["time_ratio"]], [max(fp["rmse"], 1e-5)], marker="*", s=180,
                   color="tab:orange", zorder=4,
                   label=f"footprint cap ({oc['footprint']['footprint_m']:.2f} m)")
        ax.axhline(oc["noise_floor"]["rmse"], color="grey", ls="--", lw=1,
                   label="noise floor (another seed)")
        ax.set_yscale("log")
        ax.set_xlabel("render time / full octaves")
        ax.set_ylabel("RMSE vs full octaves (sRGB)")
        ax.set_title(f"{name}: colour ≤{oc['octaves']['colour']}, bump ≤{oc['octaves']['bump']}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    res = study["resolution"]
    fig.suptitle(f"Octaves against error against time ({res[0]}×{res[1]} px, "
                 f"{study['samples']} spp; 1e-5 = identical)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_octave_cost(study, path):
    plt = _plt()
    names = [n for n in presets_of(study) if len(study["presets"][n]["colour_only"]) > 1]
    if not names:
        return False
    fig, axes = plt.subplots(1, len(names), figsize=(5.2 * len(names), 3.8), squeeze=False)
    for ax, name in zip(axes.flat, names):
        oc = study["presets"][name]
        v = oc["variants"]
        for key, label, col, slope in (("colour_only", "colour octaves (bump full)", "tab:green",
                                        oc["cost"]["per_colour_octave_s"]),
                                       ("bump_only", "bump octaves (colour full)", "tab:red",
                                        oc["cost"]["per_bump_octave_s"])):
            ks = sorted(int(k) for k in oc[key])
            t = [v[oc[key][str(k)] if str(k) in oc[key] else oc[key][k]]["seconds"] for k in ks]
            ax.plot(ks, t, "o", color=col, label=f"{label}: {slope * 1e3:.1f} ms/octave")
            if len(ks) > 1 and math.isfinite(slope):
                mean_k = sum(ks) / len(ks)
                mean_t = sum(t) / len(t)
                ax.plot(ks, [mean_t + slope * (k - mean_k) for k in ks], "-", color=col, lw=1)
        ax.set_xlabel("octave cap")
        ax.set_ylabel(f"render seconds ({study.get('clock', 'cpu')}), {study['samples']} spp")
        r = oc["cost"]
        ax.set_title(f"{name}: per node bump/colour ×{r['bump_vs_colour_per_node']:.2f}", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_mesh(study, path):
    plt = _plt()
    names = presets_of(study)
    fig, axes = plt.subplots(1, len(names), figsize=(5.6 * len(names), 4.2), squeeze=False)
    cmap = plt.get_cmap("plasma")
    for ax, name in zip(axes.flat, names):
        me = study["presets"][name]
        rows = me["rows"]
        levels = sorted({r["level"] for r in rows})
        for lev in levels:
            rs = sorted((r for r in rows if r["level"] == lev), key=lambda r: r["decimate"])
            ax.plot([r["total_seconds"] for r in rs], [max(r["samples_rms_m"], 1e-4) for r in rs],
                    "o-", color=cmap(lev / 4), label=f"subdivision {lev}")
            for r in rs:
                ax.annotate(f"÷{r['decimate']}", (r["total_seconds"], max(r["samples_rms_m"], 1e-4)),
                            textcoords="offset points", xytext=(3, 3), fontsize=7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"import + render seconds ({study.get('clock', 'cpu')}), {study['samples']} spp")
        ax.set_ylabel("height RMS vs full map at its samples (m)")
        g = me["full_grid"]
        ax.set_title(f"{name} ({g[0]}×{g[1]}, own level {me['own_level']}; 1e-4 = exact)",
                     fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_layering(study, path):
    plt = _plt()
    names = presets_of(study)
    fig, ax = plt.subplots(figsize=(8, 3.8))
    x = range(len(names))
    a = [study["presets"][n]["mix_color_over_mix_shader"] for n in names]
    b = [study["presets"][n]["mirror_over_pruned"] for n in names]
    ax.bar([i - 0.2 for i in x], a, 0.4, label="Mix Color / Mix Shader", color="tab:purple")
    ax.bar([i + 0.2 for i in x], b, 0.4, label="mirror everything / pruned", color="tab:cyan")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(list(x))
    ax.set_xticklabels([f"{n}\n({study['presets'][n]['layers']} layers)" for n in names],
                       fontsize=8)
    ax.set_ylabel("render time ratio")
    ax.set_title(f"Layering and pruning ({study['samples']} spp, "
                 f"{study['resolution'][0]}×{study['resolution'][1]} px)")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_scaling(study, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 3.9))
    sizes = sorted(int(s) for s in study["sizes"])
    if sizes:
        rows = [study["sizes"][str(s)] for s in sizes]
        axes[0].plot(sizes, [r["time_ratio"] for r in rows], "o-", label="time rtc / floor")
        axes[0].plot(sizes, [r["peak_ratio"] for r in rows], "s-", label="peak memory rtc / floor")
        axes[0].set_xscale("log", base=2)
        axes[0].set_xticks(sizes)
        axes[0].set_xticklabels([f"{s}²" for s in sizes])
        axes[0].axhline(1.0, color="k", lw=0.8)
        axes[0].set_title("terrain import: ratio to the bare floor")
        axes[0].legend(fontsize=8)
        axes[0].grid(True, alpha=0.3)
        axes[1].plot(sizes, [r["floor"]["peak_plus_mb"] for r in rows], "o-", label="floor")
        axes[1].plot(sizes, [r["rtc"]["peak_plus_mb"] for r in rows], "s-", label="rtc")
        axes[1].set_xscale("log", base=2)
        axes[1].set_yscale("log")
        axes[1].set_xticks(sizes)
        axes[1].set_xticklabels([f"{s}²" for s in sizes])
        axes[1].set_ylabel("peak RSS growth (MB)")
        axes[1].set_title("terrain import: peak memory")
        axes[1].legend(fontsize=8)
        axes[1].grid(True, which="both", alpha=0.3)
    layers = sorted(int(n) for n in study["layers"])
    if layers:
        rows = [study["layers"][str(n)] for n in layers]
        axes[2].plot(layers, [r["material"]["seconds"] for r in rows], "o-",
                     label="build_terrain_material")
        axes[2].plot(layers, [r["node_floor"]["seconds"] for r in rows], "s-",
                     label="node floor (same nodes + links, bare bpy)")
        if all("material_memo" in r for r in rows):
            axes[2].plot(layers, [r["material_memo"]["seconds"] for r in rows], "^--",
                         label="same builder, each group built once")
        axes[2].set_xscale("log", base=2)
        axes[2].set_yscale("log")
        axes[2].set_xticks(layers)
        axes[2].set_xticklabels([str(n) for n in layers])
        axes[2].set_xlabel("layers")
        axes[2].set_ylabel("CPU seconds")
        axes[2].set_title("node build")
        axes[2].legend(fontsize=8)
        axes[2].grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------
# the markdown
# ---------------------------------------------------------------------------

def _point(pts, spp, adaptive=False, denoise=False):
    return next((p for p in pts if p["samples"] == spp and p["adaptive"] == adaptive
                 and p["denoise"] == denoise), None)


def headline(data, front) -> list:
    out = []
    s, o, lay = data.get("samples"), data.get("octaves"), data.get("layering")
    names = presets_of(s) if s else (presets_of(o) if o else [])
    if names:
        out += ["| preset | RMSE at 1 / 16 / 256 spp | 256 spp s (adaptive: s, RMSE) | cheapest "
                "≤ 0.01 on the samples front | footprint cap: time, RMSE (noise floor) | Mix Color / "
                "Mix Shader: time, max diff | mirror / pruned: time, max diff |",
                "|---|---|---|---|---|---|---|"]
        for n in names:
            cells = [n]
            if s and n in s["presets"]:
                pts = s["presets"][n]["points"]
                a, b, c = (_point(pts, k) for k in (1, 16, 256))
                ad = _point(pts, 256, True)
                cells.append(" / ".join(f3(p["rmse"], 4) if p else "–" for p in (a, b, c)))
                cells.append(f"{c['seconds']:.2f} ({ad['seconds']:.2f}, {ad['rmse']:.4f})"
                             if c and ad else "–")
                ok = sorted((p for p in pts if p["rmse"] <= 0.01), key=lambda p: p["seconds"])
                cells.append(f"{cfg(ok[0])}: {ok[0]['seconds']:.2f} s, {ok[0]['rmse']:.4f}"
                             if ok else "–")
            else:
                cells += ["–"] * 3
            if o and n in o["presets"]:
                oc = o["presets"][n]
                v = oc["variants"][oc["footprint"]["key"]]
                cells.append(f"×{v['time_ratio']:.2f}, {v['rmse']:.4f} "
                             f"({oc['noise_floor']['rmse']:.4f})")
            else:
                cells.append("–")
            if lay and n in lay["presets"]:
                r = lay["presets"][n]
                cells.append(f"×{r['mix_color_over_mix_shader']:.2f}, "
                             f"{r['diff']['mix_color']['max']:.3f}")
                cells.append(f"×{r['mirror_over_pruned']:.2f}, {r['diff']['mirror']['max']:.2g}")
            else:
                cells += ["–", "–"]
            out.append("| " + " | ".join(cells) + " |")
        out += ["", "Times: CPU seconds of the render at the study's resolution; errors: RMSE of "
                "the sRGB image (0..1), max diff likewise.", ""]
    if o:
        for n in presets_of(o):
            c = o["presets"][n]["cost"]
            if math.isfinite(c["per_colour_octave_s"]) and math.isfinite(c["per_bump_octave_s"]):
                out.append(f"- **{n}**: one more colour octave {ms(c['per_colour_octave_s'])} ms, "
                           f"one more bump octave {ms(c['per_bump_octave_s'])} ms (bump / colour "
                           f"×{c['bump_vs_colour_per_octave']:.2f} per octave, "
                           f"×{c['bump_vs_colour_per_node']:.2f} per Noise node)")
    m = data.get("mesh")
    if m:
        for n in presets_of(m):
            me = m["presets"][n]
            rows = me["rows"]
            b = next(r for r in rows if r["decimate"] == 1 and r["level"] == me["own_level"])
            bits = []
            for r in sorted(rows, key=lambda r: (r["decimate"], r["level"])):
                if (r["decimate"], r["level"]) in ((1, me["own_level"] - 1), (2, me["own_level"]),
                                                   (4, me["own_level"]), (1, 0)):
                    bits.append(f"÷{r['decimate']} level {r['level']} ×{r['total_seconds'] / b['total_seconds']:.2f} "
                                f"(height RMS {r['samples_rms_m']:.3f} m, image {r['image_rmse']:.4f})")
            out.append(f"- **{n}** mesh (own: ÷1 level {me['own_level']}, {b['total_seconds']:.2f} s "
                       f"import + render, height RMS {b['samples_rms_m']:.3f} m): " + "; ".join(bits))
    sc = data.get("scaling")
    if sc and sc["sizes"]:
        out.append("- import vs floor: " + "; ".join(
            f"{n}² ×{r['time_ratio']:.2f} time, {r['rtc']['peak_plus_mb']:.0f} MB peak+ "
            f"(floor {r['floor']['peak_plus_mb']:.0f}, ×{r['peak_ratio']:.2f})"
            for n, r in sorted(sc["sizes"].items(), key=lambda kv: int(kv[0]))))
    if sc and sc["layers"]:
        out.append("- node build vs node floor: " + "; ".join(
            f"{n} layers {r['material']['seconds'] * 1e3:.0f} ms ×{r['time_ratio']:.1f}"
            + (f" (groups built once: ×{r['memo_ratio']:.1f})" if "memo_ratio" in r else "")
            for n, r in sorted(sc["layers"].items(), key=lambda kv: int(kv[0]))))
    q = data.get("quality")
    if q and q["rows"]:
        met = sum(r["measured"] <= r["target"] for r in q["rows"])
        out.append(f"- auto quality: {met} of {len(q['rows'])} picks met their target when rendered "
                   "(section 6)")
    return out


def quality_section(data, front) -> list:
    load_package()
    from rtc_terrain.terrain_model import quality as Q

    lines = ["## 6. Auto quality (`terrain_model/quality.py`)", "",
             "Given a target RMSE (sRGB 0..1), `quality.pick(target, preset)` returns the cheapest "
             "measured combination of samples configuration × octave option × decimation whose "
             "error bound — the **sum** of the parts' measured RMSEs (RMSE is a norm: the triangle "
             "inequality bounds the combined deviation) — meets the target; time = render seconds "
             "× octave time ratio + mesh set-up seconds. `quality.apply_pick(scene, pick)` turns "
             "it into a scene. Picks from this front:", "",
             "| preset | target | samples | adaptive | denoise | octaves | decimate | predicted "
             "RMSE | predicted s |", "|---|---|---|---|---|---|---|---|---|"]
    for name in front["presets"]:
        for target in (0.02, 0.01, 0.005):
            p = Q.pick(target, name, front)
            lines.append(f"| {name} | {target} | {p.samples} | {'on' if p.adaptive else 'off'} | "
                         f"{'on' if p.denoise else 'off'} | {p.octaves} | {p.decimate} | "
                         f"{p.error:.4f}{'' if p.meets_target else ' (not met)'} | {p.seconds:.2f} |")
    q = data.get("quality")
    if q:
        lines += ["", "**Validation** (`bench_quality.py`): each pick rendered as "
                  "`apply_pick` builds it, compared with the samples study's reference:", "",
                  "| preset | target | pick | predicted RMSE | measured RMSE | met |",
                  "|---|---|---|---|---|---|"]
        for r in q["rows"]:
            lines.append(f"| {r['preset']} | {r['target']} | {r['label']} | {r['predicted']:.4f} | "
                         f"{r['measured']:.4f} | {'yes' if r['measured'] <= r['target'] else 'NO'} |")
    return lines



# ---------------------------------------------------------------------------
# 7. RenderMan (bench_aqsis.py's front, read from <docs>/aqsis.json)
# ---------------------------------------------------------------------------

RENDERMAN_START, RENDERMAN_END = "<!-- renderman:start -->", "<!-- renderman:end -->"
#: The RMSE targets the section names the cheapest setting of each renderer for.
RENDERMAN_TARGETS = (0.01, 0.005, 0.003)


def _cheapest(points, target):
    ok = [p for p in points if p["rmse"] <= target]
    return min(ok, key=lambda p: p["seconds"]) if ok else None


def _setting(p) -> str:
    if p["renderer"] == "cycles":
        return f"Cycles {p['samples']} spp"
    return f"Aqsis ShadingRate {p['shading_rate']:g}, {p['pixel_samples']}×{p['pixel_samples']}"


def renderman_section(docs: pathlib.Path) -> list:
    """Section 7 from ``<docs>/aqsis.json`` (``benchmarks/bench_aqsis.py``): Aqsis's
    ShadingRate × PixelSamples and Cycles' samples, RMSE against each renderer's own
    reference and seconds, side by side; [] when the bench has not run."""
    path = docs / "aqsis.json"
    if not path.is_file():
        return []
    data = json.loads(path.read_text())
    front = data.get("front") or []
    if not front:
        return []
    presets = list(dict.fromkeys(p["preset"] for p in front))
    L = [RENDERMAN_START, "## 7. RenderMan: what accuracy costs in Aqsis, beside Cycles", "",
         f"From `benchmarks/bench_aqsis.py` ({data.get('machine', 'see aqsis.json')}; "
         "[aqsis.md](aqsis.md) has the whole study, [../aqsis.md](../aqsis.md) the analysis). "
         "Both renderers at the same size in the same run; RMSE of the 8-bit sRGB image "
         "(OpenImageIO `compare`) against each renderer's own reference — Aqsis at "
         "ShadingRate 0.03 with 16×16 pixel samples, Cycles at 1024 spp — and seconds of the "
         "whole `aqsis` run (its shadow-map pass included) or of Cycles' render, wall clock.",
         "", "![RenderMan front](aqsis_front.png)", ""]
    for name in presets:
        pts = [p for p in front if p["preset"] == name]
        aq = [p for p in pts if p["renderer"] == "aqsis"]
        cy = [p for p in pts if p["renderer"] == "cycles"]
        rates = sorted({p["shading_rate"] for p in aq}, reverse=True)
        ps = sorted({p["pixel_samples"] for p in aq})
        L += [f"### {name}", "",
              "| Aqsis ShadingRate | " + " | ".join(f"{n}×{n}" for n in ps) + " |",
              "|---|" + "---|" * len(ps)]
        for r in rates:
            cells = []
            for n in ps:
                hit = [p for p in aq if p["shading_rate"] == r and p["pixel_samples"] == n]
                cells.append(f"{hit[0]['rmse']:.4f} in {hit[0]['seconds']:.1f} s" if hit else "–")
            L.append(f"| {r:g} | " + " | ".join(cells) + " |")
        if cy:
            L += ["", "| Cycles | " + " | ".join(f"{p['samples']} spp" for p in cy) + " |",
                  "|---|" + "---|" * len(cy),
                  "| RMSE in s | " + " | ".join(f"{p['rmse']:.4f} in {p['seconds']:.1f} s"
                                                for p in cy) + " |"]
        L.append("")
        for target in RENDERMAN_TARGETS:
            a, c = _cheapest(aq, target), _cheapest(cy, target)
            say = lambda p: (f"{_setting(p)} ({p['rmse']:.4f} in {p['seconds']:.1f} s)"  # noqa: E731
                             if p else "none measured")
            L.append(f"- cheapest at RMSE ≤ {target:g}: {say(a)}; {say(c)}")
        floor = min((p["rmse_vs_cycles"] for p in aq if p.get("rmse_vs_cycles") is not None),
                    default=None)
        if floor is not None:
            L.append(f"- Aqsis against Cycles' 1024-spp reference: at best {floor:.4f} (the "
                     "renderers' agreement, not Aqsis's own error; docs/aqsis.md)")
        L.append("")
    return L + [RENDERMAN_END]


def splice_renderman(text: str, section: list) -> str:
    """``text`` (a report) with its RenderMan section replaced by ``section``, or inserted
    before "## Caveats" (at the end when there is none)."""
    block = "\n".join(section)
    if RENDERMAN_START in text and RENDERMAN_END in text:
        head, rest = text.split(RENDERMAN_START, 1)
        return head + block + rest.split(RENDERMAN_END, 1)[1]
    if not section:
        return text
    at = text.find("## Caveats")
    if at < 0:
        return text.rstrip("\n") + "\n\n" + block + "\n"
    return text[:at] + block + "\n\n" + text[at:]


def refresh_renderman(docs: pathlib.Path) -> bool:
    """Rewrite only section 7 of ``<docs>/report.md`` from ``<docs>/aqsis.json`` (what
    ``bench_aqsis.py`` calls after its run); False when there is no report yet."""
    report = docs / "report.md"
    if not report.is_file():
        return False
    report.write_text(splice_renderman(report.read_text(), renderman_section(docs)))
    return True


def write_report(data, front, docs: pathlib.Path, quick: bool) -> str:
    L = []
    s = data.get("samples", {})
    mach = s.get("machine") or next((d.get("machine") for d in data.values()
                                     if isinstance(d, dict) and d.get("machine")), machine())
    L += ["# RTC Terrain benchmarks: what accuracy costs, what pruning saves", "",
          f"Machine: **{mach}** (shared with other users while measured). "
          f"Generated {datetime.date.today().isoformat()} by "
          f"`.venv/bin/python benchmarks/run_all.py{' --quick' if quick else ''}` "
          "(see `benchmarks/README.md`).", "",
          "Method, common to every study: renders are in-process Cycles (CPU) renders of the "
          "presets in `scenes/` at a reduced resolution, written as 32-bit float EXR; only "
          "`bpy.ops.render.render` is timed, with Cycles persistent data on and one untimed "
          "1-sample render after anything that makes Cycles re-synchronise the scene. **Times "
          "are CPU seconds of the Blender process** (all render threads; the wall clock is in "
          "the JSON too): the machine was shared, which inflates wall time unpredictably and "
          "CPU time much less. Every time is the median of ≥ 3 repeats taken side by side "
          "(every variant once a round, rounds alternate direction) and is read as a ratio. "
          "Errors are OpenImageIO's `ImageBufAlgo.compare` on the sRGB display image "
          "(`colorconvert` linear → sRGB, clipped to 0..1): RMSE, max difference and PSNR "
          "from the RMSE; 1/255 ≈ 0.0039 is one 8-bit level. Every terrain material renders with "
          "emission sampling `NONE`, as `material.no_light_sampling` sets it (with Blender's "
          "`AUTO` the ambient emission turns every terrain triangle into a light: the first "
          "render (scene sync + 16 samples, 64×40 px) of mountains, 257² at subdivision 2, took "
          "28.7 s instead of 1.9 s in a probe here). The preset files' "
          "SHA-256 are in the JSON and in `front.json`.", ""]
    run = data.get("run")
    if run and run.get("seconds"):
        line = ("Suite wall time: " + ", ".join(f"{k} {v / 60:.1f} min"
                                                for k, v in run["seconds"].items())
                + f"; total {run['total_seconds'] / 60:.1f} min")
        if run.get("total_cpu_seconds"):
            line += (f" (CPU time of the study processes {run['total_cpu_seconds'] / 60:.1f} min; "
                     "on an otherwise idle machine the wall time is about that over the cores "
                     "the renders use)")
        L += [line + ".", ""]
    L += ["## Headline", ""] + headline(data, front) + [""]

    if s:
        res = s["resolution"]
        L += ["## 1. Samples against error against time", "",
              f"Each preset at {res[0]}×{res[1]} px; samples {s['spp']}; adaptive sampling off / "
              f"on (threshold {s['adaptive_threshold']}, automatic min samples); denoiser off / on "
              "(OpenImageDenoise, albedo + normal, prefilter accurate). Reference: "
              f"{s['presets'][presets_of(s)[0]]['reference']['samples']} samples, adaptive and "
              "denoiser off, **another seed** (so the reference does not contain the sweep's own "
              "samples). The scene is synchronised once per preset (its seconds below: "
              "`sync`).", "", "![samples](samples_front.png)", ""]
        for name in presets_of(s):
            sp = s["presets"][name]
            L += [f"### {name}", "",
                  f"{sp['layers']} layers, terrain {sp['terrain'][0]}×{sp['terrain'][1]} at render "
                  f"subdivision {sp['subdivision_render']}; build {sp['build_seconds']:.2f} s, "
                  f"sync {sp['sync_seconds']:.2f} s, reference {sp['reference']['seconds']:.1f} s.",
                  "", "| config | seconds | RMSE | max | PSNR dB | front |", "|---|---|---|---|---|---|"]
            for p in sorted(sp["points"], key=lambda p: (p["samples"], p["adaptive"], p["denoise"])):
                L.append(f"| {cfg(p)} | {p['seconds']:.3f} | {p['rmse']:.4f} | {p['max']:.3f} | "
                         f"{p['psnr']:.1f} | {'●' if p['pareto'] else ''} |")
            L.append("")
        es = s.get("emission_sampling_study")
        if es:
            L += [f"### Emission sampling ({es['preset']})", "",
                  "The material's ambient term is an Emission. With Blender's default emission "
                  "sampling (`AUTO`) Cycles puts every emissive terrain triangle into its light "
                  "tree; `NONE` (what `material.no_light_sampling` now sets, and what these "
                  "benchmarks use) leaves it to camera and bounce rays. Same scene, same seed, "
                  "against the same reference:", "",
                  "| emission sampling | re-sync s (wall) | samples | seconds | RMSE |",
                  "|---|---|---|---|---|"]
            for mode in ("AUTO", "NONE"):
                for p in es[mode]["points"]:
                    L.append(f"| {mode} | {es[mode]['sync_seconds']:.1f} | {p['samples']} | "
                             f"{p['seconds']:.3f} | {p['rmse']:.4f} |")
            L.append("")

    o = data.get("octaves")
    if o:
        res = o["resolution"]
        L += ["## 2. Octaves against error against time", "",
              f"{res[0]}×{res[1]} px, {o['samples']} spp, render subdivision capped at "
              f"{o['subdivision_cap']} (each variant is a material switch, which re-syncs the "
              "mesh; shading cost per sample does not depend on the level). `k<n>`: colour and "
              "bump octaves capped at n (`plan_for(..., max_colour_octaves=n, "
              "max_bump_octaves=n)`); `c<n>` / `b<n>`: only colour / only bump capped; "
              "`footprint`: per layer, the octaves whose wavelength 1/f is finer than the pixel "
              "footprint at the nearest visible terrain dropped (at least one kept). Error: "
              "against the full octaves at the same samples and seed (the bias of the cap; the "
              "noise is largely common); the noise floor is the full octaves against another "
              "seed.", "", "![octaves](octaves.png)", ""]
        if (docs / "octave_cost.png").is_file():
            L += ["![octave cost](octave_cost.png)", ""]
        L += ["| preset | full s | footprint m (distance numpy / bpy) | footprint cap = | caps "
              "kept per layer at bench width / native width | time ratio | "
              "RMSE | colour-only cap: time / RMSE | bump-only cap: time / RMSE | noise floor |",
              "|---|---|---|---|---|---|---|---|---|---|"]
        visible = []
        for name in presets_of(o):
            oc = o["presets"][name]
            fp = oc["footprint"]
            v = oc["variants"][fp["key"]]
            halves = []
            for part in ("colour_key", "bump_key"):
                h = oc["variants"].get(fp.get(part, ""), None)
                halves.append(f"{h['time_ratio']:.2f} / {h['rmse']:.4f}" if h else "–")
            if v["rmse"] > oc["noise_floor"]["rmse"]:
                visible.append(name)
            L.append(f"| {name} | {oc['variants']['full']['seconds']:.3f} | {fp['footprint_m']:.3f} "
                     f"({fp['distance_m']:.1f} / {fp['bpy_distance_m']:.1f} m) | {fp['key']} | "
                     f"{fmt_caps(fp['caps'])} / {fmt_caps(fp['native_caps'])} (full "
                     f"{fmt_caps(fp['full_caps'])}) | "
                     f"{v['time_ratio']:.2f} | {v['rmse']:.4f} | {halves[0]} | {halves[1]} | "
                     f"{oc['noise_floor']['rmse']:.4f} |")
        L += ["", "The footprint cap's error is below the noise floor (invisible under the "
              "sampling noise of this sample count) for "
              + (", ".join(n for n in presets_of(o) if n not in visible) or "no preset")
              + ("; it is above it for " + ", ".join(visible) + "." if visible else ".")]
        for name in visible:
            oc = o["presets"][name]
            fp = oc["footprint"]
            hc = oc["variants"].get(fp.get("colour_key", ""))
            hb = oc["variants"].get(fp.get("bump_key", ""))
            if hc and hb:
                part = "colour" if hc["rmse"] >= hb["rmse"] else "bump"
                L.append(f"In {name} the {part} half of the cap carries it (colour-only RMSE "
                         f"{hc['rmse']:.4f}, bump-only {hb['rmse']:.4f}).")
        L += ["", "Dropping sub-pixel octaves is not neutral in general. A dropped colour "
              "octave takes its *mean* out of T (|noise| averages 0.216 of its amplitude, "
              "measured with the reference noise), which shifts the colour mix even where the "
              "octave itself is invisible; a layer whose noise starts fine (mountains_ii's rock: "
              "f = 0.75 /m, 2 of 4 octaves kept at 0.35 m) loses a large part of T. A "
              "mean-preserving cap — each dropped octave replaced by 0.216·a_i, a constant — "
              "would remove that bias at no cost (not built: it needs a constant term in the "
              "Turbulence group). With persistence 0.5 every bump octave adds the same slope "
              "(a_i·f_i is constant), so sub-pixel bump octaves also change a pixel's average "
              "shading, as roughness does; here the bump-only caps stay under the noise floor.", ""]
        L += ["", "Joint caps (time ratio / RMSE vs full):", ""]
        for name in presets_of(o):
            oc = o["presets"][name]
            L.append(f"- {name}: " + ", ".join(
                f"k{k} ×{oc['variants'][key]['time_ratio']:.2f}/{oc['variants'][key]['rmse']:.4f}"
                for k, key in sorted(oc["joint"].items(), key=lambda kv: int(kv[0]))))
        L += ["", "Cost of one more octave (least-squares slope of seconds against the cap) and "
              "of one more Noise Texture node (regression over every variant: seconds = t0 + "
              "a·colour nodes + b·bump nodes):", "",
              "| preset | colour turbulences / layer | per colour octave ms | per bump octave ms "
              "| bump / colour per octave | per colour node ms | per bump node ms | bump / colour "
              "per node |", "|---|---|---|---|---|---|---|---|"]
        for name in [n for n in presets_of(o) if len(o["presets"][n]["colour_only"]) > 1]:
            c = o["presets"][name]["cost"]
            pn = c["per_node"]
            L.append(f"| {name} | {o['presets'][name]['colour_turbulences_per_layer']} | "
                     f"{ms(c['per_colour_octave_s'])} ± {ms(c['per_colour_octave_se'])} | "
                     f"{ms(c['per_bump_octave_s'])} ± {ms(c['per_bump_octave_se'])} | "
                     f"{f3(c['bump_vs_colour_per_octave'], 2)} | {ms(pn['colour_s'])} ± "
                     f"{ms(pn.get('colour_se', float('nan')))} | {ms(pn['bump_s'])} ± "
                     f"{ms(pn.get('bump_se', float('nan')))} | {f3(c['bump_vs_colour_per_node'], 2)} |")
        L += ["", "A colour octave adds one Noise node to each of a layer's (up to) three colour "
              "turbulences; a bump octave adds one node, which the Bump node evaluates three "
              "times (design-notes §2). So *per node* a bump octave costs about three colour "
              "nodes; *per octave of the layer setting* the two are closer, as one colour octave "
              "is three nodes. In multi-layer presets a layer's nodes cost only where it shows "
              "(Mix Shader skipping), which blurs the per-node regression.", ""]

    m = data.get("mesh")
    if m:
        L += ["## 3. Mesh resolution", "",
              f"Every decimation × subdivision combination built from scratch (`build_scene`) and "
              f"rendered at {m['resolution'][0]}×{m['resolution'][1]} px, {m['samples']} spp: "
              "*import* = `build_scene`, *cold* = first render (subdivision, BVH, sampling), "
              "*warm* = a second render (sampling only). Height errors against the "
              "full-resolution map: `decimate` = `terrain.decimate`'s RMS; `vertices` = the "
              "evaluated mesh's vertices against the full map sampled at their x, y; `samples` = "
              "the evaluated surface (vertical rays against it) at every original sample. The "
              "image RMSE is against factor 1 at the preset's own level. Combinations over "
              f"{m['max_faces'] / 1e6:.1f} M render faces are skipped.", "", "![mesh](mesh.png)", ""]
        for name in presets_of(m):
            me = m["presets"][name]
            b = next(r for r in me["rows"] if r["decimate"] == 1 and r["level"] == me["own_level"])
            L += [f"### {name} ({me['full_grid'][0]}×{me['full_grid'][1]} at {me['cell_size_m']:g} m, "
                  f"relief {me['height_range_m']:.1f} m, own level {me['own_level']})", "",
                  "| decimate | level | faces | import s | cold s | warm s | import+render / own | "
                  "decimate RMS m | vertices RMS m | samples RMS m | image RMSE |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
            for r in sorted(me["rows"], key=lambda r: (r["decimate"], r["level"])):
                L.append(f"| {r['decimate']} | {r['level']} | {r['faces']} | {r['import_seconds']:.3f} | "
                         f"{r['cold_seconds']:.3f} | {r['warm_seconds']:.3f} | "
                         f"{r['total_seconds'] / b['total_seconds']:.2f} | {r['decimate_rms_m']:.3f} | "
                         f"{r['vertices_rms_m']:.3f} | {r['samples_rms_m']:.3f} | {r['image_rmse']:.4f} |")
            L.append("")
        L += ["At level ≥ 1 the `samples` error does not change with the level: with the limit "
              "surface on, the refined vertices at the original sample positions already lie on "
              "the B-spline limit surface, which smooths (does not interpolate) the samples.", ""]

    lay = data.get("layering")
    if lay:
        L += ["## 4. Effects on demand", "",
              f"Three materials of the same plan, {lay['resolution'][0]}×{lay['resolution'][1]} px, "
              f"{lay['samples']} spp, render subdivision capped at {lay['subdivision_cap']}: the "
              "shipped one (only the modules the plan needs; layers as nested Mix Shader "
              "closures), **Mix Color** (same modules, one Diffuse BSDF fed by Mix Color / Mix "
              "Vector layering of the same colours and bump normals; "
              "`benchmarks/material_variants.py`) and **mirror everything** (every module for "
              "every layer, switched-off features as zero amplitudes / neutral limits). Node "
              "counts are flattened (groups expanded), before Cycles' constant folding. "
              "`benchmarks/bench_layering.py` prints the same on its own.", "",
              "![layering](layering.png)", "",
              "| preset | layers | Mix Shader s | Mix Color s | ratio | max diff | RMSE diff | "
              "mirror s | ratio | max diff | noise floor max / RMSE | nodes shipped / mix color / "
              "mirror | unlit Mix Color vs Mix Shader (linear max) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for name in presets_of(lay):
            r = lay["presets"][name]
            n = r["node_counts"]
            L.append(f"| {name} | {r['layers']} | {r['seconds']['shipped']:.3f} | "
                     f"{r['seconds']['mix_color']:.3f} | {r['mix_color_over_mix_shader']:.2f} | "
                     f"{r['diff']['mix_color']['max']:.4f} | {r['diff']['mix_color']['rmse']:.4f} | "
                     f"{r['seconds']['mirror']:.3f} | {r['mirror_over_pruned']:.2f} | "
                     f"{r['diff']['mirror']['max']:.2g} | {r['noise_floor']['max']:.3f} / "
                     f"{r['noise_floor']['rmse']:.4f} | {n['shipped']} / {n['mix_color']} / "
                     f"{n['mirror']} | {r['unlit_linear_diff']['mix_color']['max']:.2g} |")
        L += ["", "Lit, Mix Color is a different model inside crossover bands (it mixes normals, "
              "then lights once; RTC lights each layer with its own normal, then mixes), so its "
              "difference is real but small against the noise floor. Unlit both compute the same "
              "tree-resolved colour; they differ by float rounding only. The mirror graph renders "
              "the same pixels: Cycles folds a zero amplitude (x · 0) and everything fed only by "
              "it, so what remains is the always-1 limits, which it cannot fold (their input, "
              "height or slope, varies).", ""]

    sc = data.get("scaling")
    if sc:
        L += ["## 5. Scaling", "",
              "Fresh process per measurement, median of the repeats; `peak+` = growth of the "
              "process's peak RSS during the timed step. Floor (import) = `np.fromfile` + "
              "`foreach_set` of precomputed arrays (`bench_import.py`); rtc = `load_heightmap` + "
              "`build_terrain_object`. Node floor = the same number of nodes and links made with "
              "bare `nodes.new` / `links.new`.", "", "![scaling](scaling.png)", "",
              "| size | floor s | rtc s | ratio | floor peak+ MB | rtc peak+ MB | ratio | rtc maxrss MB |",
              "|---|---|---|---|---|---|---|---|"]
        for n, r in sorted(sc["sizes"].items(), key=lambda kv: int(kv[0])):
            L.append(f"| {n}² | {r['floor']['seconds']:.3f} | {r['rtc']['seconds']:.3f} | "
                     f"{r['time_ratio']:.2f} | {r['floor']['peak_plus_mb']:.0f} | "
                     f"{r['rtc']['peak_plus_mb']:.0f} | {r['peak_ratio']:.2f} | "
                     f"{r['rtc']['maxrss_mb']:.0f} |")
        memo = any("material_memo" in r for r in sc["layers"].values())  # older runs' what-if
        L += ["", "| layers | nodes / links / groups written | material ms | node floor ms | ratio "
              + ("| groups built once ms | ratio " if memo else "") + "| material peak+ MB |",
              "|---|---|---|---|---|" + ("---|---|" if memo else "") + "---|"]
        for n, r in sorted(sc["layers"].items(), key=lambda kv: int(kv[0])):
            what_if = (f"{ms(r.get('material_memo', {}).get('seconds', float('nan')))} | "
                       f"{f3(r.get('memo_ratio'), 2)} | ") if memo else ""
            L.append(f"| {n} | {r['nodes']} / {r['links']} / {r['groups']} | "
                     f"{r['material']['seconds'] * 1e3:.1f} | {r['node_floor']['seconds'] * 1e3:.1f} | "
                     f"{r['time_ratio']:.2f} | {what_if}"
                     f"{r['material']['peak_plus_mb']:.1f} |")
        L += ["", "`build_terrain_material` (re)builds each shared group (Turbulence n, Four "
              "Colour, Bump, Resolve …) once per build, however many group nodes use it "
              "(`datablocks.GroupRegistry`): the groups column counts them. Clearing and "
              "refilling a shared group at every group node instead (the builder before "
              "that change) cost ×3–7 the node floor at 1–32 layers, as Blender updates every "
              "user of a group each time it is refilled."]
        if sc["sizes"] and "1025" in sc["sizes"] and sc["layers"]:
            fl = sc["sizes"]["1025"]["floor"]["seconds"]
            L += ["", "Against the 1025² import floor: " + ", ".join(
                f"{n} layers ×{r['material']['seconds'] / fl:.2f}"
                for n, r in sorted(sc["layers"].items(), key=lambda kv: int(kv[0])))]
        L.append("")

    if front.get("presets"):
        L += quality_section(data, front) + [""]
    section = renderman_section(docs)
    if section:
        L += section + [""]
    L += ["## Caveats", "",
          "- Reduced resolution: render times scale with the pixel count; the per-pixel error "
          "of a given sample count barely does, the denoiser's does (it has less context at "
          "64 px). The front and the octave caps are for the front's resolution; the footprint "
          "cap depends on the width (the tables list the caps at the presets' own width).",
          "- Octave and layering studies cap the render subdivision (see above); the samples "
          "study renders the presets' own levels.",
          "- Each error is one deterministic render (the same seed gives the same image; the "
          "JSON records whether the repeats agreed).", ""]
    text = "\n".join(L)
    (docs / "report.md").write_text(text)
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", type=pathlib.Path, default=ROOT / "benchmarks" / "out")
    ap.add_argument("--docs", type=pathlib.Path, default=ROOT / "docs" / "benchmarks")
    ap.add_argument("--front-only", action="store_true")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--renderman-only", action="store_true",
                    help="rewrite only section 7 of report.md from aqsis.json "
                         "(benchmarks/bench_aqsis.py's output)")
    args = ap.parse_args(argv)
    if args.renderman_only:
        if not refresh_renderman(args.docs):
            print(f"report: no {args.docs / 'report.md'} to update: run benchmarks/run_all.py",
                  file=sys.stderr)
            return 2
        print(f"wrote section 7 of {args.docs / 'report.md'}")
        return 0
    data = load(args.out_dir)
    args.docs.mkdir(parents=True, exist_ok=True)
    front = build_front(data)
    if front["presets"]:
        (args.docs / "front.json").write_text(json.dumps(front, indent=1))
    if args.front_only:
        return 0
    if "samples" in data:
        plot_samples(data["samples"], args.docs / "samples_front.png")
    if "octaves" in data:
        plot_octaves(data["octaves"], args.docs / "octaves.png")
        plot_octave_cost(data["octaves"], args.docs / "octave_cost.png")
    if "mesh" in data:
        plot_mesh(data["mesh"], args.docs / "mesh.png")
    if "layering" in data:
        plot_layering(data["layering"], args.docs / "layering.png")
    if "scaling" in data:
        plot_scaling(data["scaling"], args.docs / "scaling.png")
    write_report(data, front, args.docs, args.quick)
    print(f"wrote {args.docs / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
