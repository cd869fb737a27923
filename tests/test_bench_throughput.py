"""The training benchmark: FLOPs of an update, its time and the fraction of the matmul rate."""

from __future__ import annotations

import json

import pytest
import torch

from marl_uav.bench.throughput import FlopCount, main, replay_seconds


def test_flop_count_sums_the_registry_formulas():
    a, b, w = torch.randn(64, 128), torch.randn(128, 32), torch.randn(16, 32)
    with FlopCount() as counter:
        torch.nn.functional.linear(a @ b, w)
    assert counter.flops == 2 * 64 * 128 * 32 + 2 * 64 * 32 * 16


def test_bench_writes_the_update_cost_and_its_fraction_of_the_matmul_rate(tmp_path):
    out = tmp_path / "bench.json"
    args = ["--scenario", "small", "--batch-size", "16", "--num-envs", "4", "--seconds", "0.4"]
    main(
        [
            *args,
            "--threads",
            "1",
            "--algorithms",
            "sac,sac_tla,sac_tla_set",
            "--modes",
            "eager",
            "--json",
            str(out),
        ]
    )
    result = json.loads(out.read_text())
    assert result["matmul_gflops"] > 0 and result["threads"] == 1 and result["batch"] == 16
    sac, tla = result["eager"]["sac"], result["eager"]["sac_tla"]
    for row in (sac, tla):
        assert row["update_ms"] > 0 and 0 < row["peak_fraction"] < 1
        achieved = row["gflops"] / (row["update_ms"] / 1e3)
        assert row["peak_fraction"] == pytest.approx(achieved / result["matmul_gflops"])
        # the matmuls alone take part of the step, so they run at a higher rate than it
        assert 0 < row["gemm_ms"] < row["update_ms"]
        assert row["gemm_peak_fraction"] > row["peak_fraction"]
    assert tla["gflops"] > sac["gflops"]  # the recurrent encoder over the window adds work
    # The set front end embeds every SN of every window step: more work than the flat MLP.
    assert result["eager"]["sac_tla_set"]["gflops"] > tla["gflops"]


def test_flop_count_records_the_matmuls_with_their_layouts_for_the_replay():
    a, b, w = torch.randn(64, 128), torch.randn(128, 32), torch.randn(16, 32)
    with FlopCount() as counter:
        torch.nn.functional.linear(torch.relu(a @ b), w)
    # mm and the linear's addmm/mm, with the operands' layouts (the weight is transposed)
    assert len(counter.calls) == 2
    func, args, _ = counter.calls[1]
    assert [spec.size for spec in args if hasattr(spec, "size")][-1] == (32, 16)
    assert replay_seconds(counter.calls, seconds=0.05) > 0


def test_repeats_give_each_ratio_from_the_same_turn_and_the_median_row(tmp_path):
    out = tmp_path / "bench.json"
    args = ["--scenario", "small", "--batch-size", "16", "--num-envs", "4", "--seconds", "0.2"]
    algorithms = ["--algorithms", "sac_tla,sac_tla_set", "--modes", "eager"]
    main([*args, "--threads", "1", *algorithms, "--repeats", "3", "--json", str(out)])
    result = json.loads(out.read_text())
    times = result["repeats"]["eager"]["update_ms"]
    assert len(times["sac_tla"]) == len(times["sac_tla_set"]) == 3
    ratios = result["repeats"]["eager"]["x_sac_tla"]["sac_tla_set"]
    pairs = zip(times["sac_tla_set"], times["sac_tla"], strict=True)
    assert ratios == pytest.approx([s / f for s, f in pairs])
    for name in ("sac_tla", "sac_tla_set"):  # the row is the median repeat
        assert result["eager"][name]["update_ms"] == sorted(times[name])[1]


def test_no_repeats_is_refused():
    with pytest.raises(SystemExit):
        main(["--repeats", "0"])
