"""The benchmark report's RenderMan section (benchmarks/report.py, section 7).

``report.renderman_section`` turns ``aqsis.json``'s front into tables and the cheapest
setting of each renderer at each RMSE target; ``splice_renderman`` puts it before the
caveats, replaces it on a rerun (idempotent) and leaves the rest of the report alone; the
committed report carries the committed front.
"""

from __future__ import annotations

import json
import pathlib
import sys

import pytest

BENCH = pathlib.Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))
import report  # noqa: E402


ROOT = BENCH.parent


def _front():
    pts = []
    for sr, ps, rmse, s in ((1.0, 2, 0.008, 2.0), (1.0, 4, 0.006, 2.2), (0.25, 4, 0.0029, 5.0),
                            (0.25, 2, 0.0045, 4.8), (4.0, 2, 0.015, 1.5)):
        pts.append({"preset": "p", "renderer": "aqsis", "shading_rate": sr, "pixel_samples": ps,
                    "rmse": rmse, "rmse_vs_cycles": rmse + 0.005, "seconds": s})
    for spp, rmse, s in ((16, 0.0073, 4.0), (64, 0.0033, 16.0), (256, 0.0018, 64.0)):
        pts.append({"preset": "p", "renderer": "cycles", "samples": spp, "rmse": rmse,
                    "seconds": s})
    return pts


def test_renderman_section_names_the_cheapest_setting_at_each_target(tmp_path):
    (tmp_path / "aqsis.json").write_text(json.dumps({"machine": "m", "front": _front()}))
    text = "\n".join(report.renderman_section(tmp_path))
    assert "| Aqsis ShadingRate | 2×2 | 4×4 |" in text
    assert "| 4 | 0.0150 in 1.5 s | – |\n| 1 | 0.0080 in 2.0 s | 0.0060 in 2.2 s |" in text
    assert "| 0.25 | 0.0045 in 4.8 s | 0.0029 in 5.0 s |" in text
    assert "| RMSE in s | 0.0073 in 4.0 s | 0.0033 in 16.0 s | 0.0018 in 64.0 s |" in text
    assert ("cheapest at RMSE ≤ 0.01: Aqsis ShadingRate 1, 2×2 (0.0080 in 2.0 s); "
            "Cycles 16 spp (0.0073 in 4.0 s)") in text
    assert ("cheapest at RMSE ≤ 0.005: Aqsis ShadingRate 0.25, 2×2 (0.0045 in 4.8 s); "
            "Cycles 64 spp (0.0033 in 16.0 s)") in text
    assert ("cheapest at RMSE ≤ 0.003: Aqsis ShadingRate 0.25, 4×4 (0.0029 in 5.0 s); "
            "Cycles 256 spp (0.0018 in 64.0 s)") in text
    assert "at best 0.0079" in text


def test_no_aqsis_json_no_section(tmp_path):
    assert report.renderman_section(tmp_path) == []
    assert report.refresh_renderman(tmp_path) is False        # no report.md either


def test_splice_inserts_before_caveats_then_replaces_in_place(tmp_path):
    (tmp_path / "aqsis.json").write_text(json.dumps({"machine": "m", "front": _front()}))
    original = "# R\n\n## 6. Auto\n\nsix\n\n## Caveats\n\n- one\n"
    (tmp_path / "report.md").write_text(original)
    assert report.refresh_renderman(tmp_path)
    once = (tmp_path / "report.md").read_text()
    assert once.index("## 6. Auto") < once.index("## 7. RenderMan") < once.index("## Caveats")
    assert once.replace("\n".join(report.renderman_section(tmp_path)) + "\n\n", "") == original
    assert report.refresh_renderman(tmp_path)
    assert (tmp_path / "report.md").read_text() == once           # a rerun replaces, not adds


def test_shipped_report_carries_the_renderman_front():
    docs = ROOT / "docs" / "benchmarks"
    text = (docs / "report.md").read_text()
    assert "\n".join(report.renderman_section(docs)) in text, (
        "docs/benchmarks/report.md's section 7 is stale: run "
        ".venv/bin/python benchmarks/report.py --renderman-only")
