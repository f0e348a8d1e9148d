"""Run every benchmark study and write the report (issue: what accuracy costs).

    .venv/bin/python benchmarks/run_all.py            # full: docs/benchmarks/report.md + plots
    .venv/bin/python benchmarks/run_all.py --quick    # smoke run, a few minutes:
                                                      # benchmarks/out/quick/report/report.md
    .venv/bin/python benchmarks/run_all.py --only octaves layering   # some studies, then report
    .venv/bin/python benchmarks/run_all.py --report-only             # re-plot existing JSON

Each study runs in its own process (a fresh Blender each) and writes
``<out>/<study>.json``; then ``report.py`` writes the front
(``front.json``), ``bench_quality.py`` validates ``quality.py``'s picks with
real renders, and ``report.py`` writes ``report.md`` and the PNG plots.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
STUDIES = ("samples", "octaves", "mesh", "layering", "scaling")
ENV = dict(os.environ)
FAILED: list = []
CPU: dict = {}


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(cmd, log) -> float:
    t0 = time.perf_counter()
    c0 = _children_cpu()
    print("$ " + " ".join(str(c) for c in cmd), flush=True)
    with subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, bufsize=1, env=ENV) as p:
        for line in p.stdout:
            if line.startswith(("Fra:", "Saved:")) or "CUEW" in line or " | Saved: " in line:
                continue
            sys.stdout.write(line)
            log.write(line)
        rc = p.wait()
    if rc:
        FAILED.append(pathlib.Path(str(cmd[1])).name)
        msg = f"!! {cmd[1]} failed with exit status {rc}; going on with the rest\n"
        sys.stdout.write(msg)
        log.write(msg)
    CPU[pathlib.Path(str(cmd[1])).stem] = _children_cpu() - c0
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes and few presets (minutes)")
    ap.add_argument("--only", nargs="+", choices=STUDIES)
    ap.add_argument("--skip", nargs="+", choices=STUDIES, default=[])
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--no-validate", action="store_true", help="skip bench_quality.py")
    ap.add_argument("--out-dir", type=pathlib.Path)
    ap.add_argument("--docs", type=pathlib.Path)
    args = ap.parse_args(argv)
    out = args.out_dir or (HERE / "out" / ("quick" if args.quick else ""))
    docs = args.docs or (out / "report" if args.quick else ROOT / "docs" / "benchmarks")
    out.mkdir(parents=True, exist_ok=True)
    docs.mkdir(parents=True, exist_ok=True)
    ENV["RTC_BENCH_WORKDIR"] = str(out / "renders")
    py = sys.executable
    quick = ["--quick"] if args.quick else []
    wanted = [s for s in (args.only or STUDIES) if s not in args.skip]
    timings = {}
    log_path = out / "run.log"
    t_all = time.perf_counter()
    with open(log_path, "a") as log:
        if not args.report_only:
            for study in wanted:
                timings[study] = run([py, HERE / f"bench_{study}.py", *quick, "--json",
                                      out / f"{study}.json"], log)
        common = ["--out-dir", out, "--docs", docs, *quick]
        run([py, HERE / "report.py", *common, "--front-only"], log)
        if not args.report_only and not args.no_validate and (docs / "front.json").is_file():
            timings["quality"] = run([py, HERE / "bench_quality.py", "--front",
                                      docs / "front.json", "--workdir", out / "renders",
                                      "--json", out / "quality.json",
                                      *(["--targets", "0.03"] if args.quick else [])], log)
        if not args.report_only:
            record = {"seconds": timings, "total_seconds": time.perf_counter() - t_all,
                      "cpu_seconds": CPU, "total_cpu_seconds": sum(CPU.values()),
                      "quick": args.quick}
            old = out / "run.json"
            if args.only and old.is_file():      # a partial run updates the full run's record
                prev = json.loads(old.read_text())
                record["seconds"] = {**prev.get("seconds", {}), **timings}
                record["cpu_seconds"] = {**prev.get("cpu_seconds", {}), **CPU}
                record["total_seconds"] = sum(record["seconds"].values())
                if len(record["cpu_seconds"]) >= len(record["seconds"]):
                    record["total_cpu_seconds"] = sum(record["cpu_seconds"].values())
                else:
                    record.pop("total_cpu_seconds")
            old.write_text(json.dumps(record, indent=1))
        run([py, HERE / "report.py", *common], log)
    print(f"done in {time.perf_counter() - t_all:.0f} s: {docs / 'report.md'}"
          + (f"; FAILED: {', '.join(FAILED)}" if FAILED else ""))
    return 1 if FAILED else 0


if __name__ == "__main__":
    sys.exit(main())
