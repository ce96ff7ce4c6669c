"""The compiled latency path: a bucket compiled from the exported graph gives the graph's
predictions; the engine picks it for one scene that fits and ONNX Runtime for everything
else, and falls back to ONNX Runtime alone wherever the artifacts cannot load."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from model_export.compile import compile_bucket
from model_export.onnx_export import example_inputs
from sfmgnet.engine import Engine, SceneInput

SHIPPED = Path("models/sfmgnet.onnx")


def scenes(n_agents: int, seed: int, n_scenes: int = 1, segments: int = 3,
           circles: int = 1) -> list[SceneInput]:
    x = example_inputs(n_scenes, n_agents, segments, circles, seed=seed, window_steps=29)
    return [SceneInput(x["window"][s], x["goal"][s], x["group_id"][s],
                       x["segments"][s][x["segment_mask"][s]],
                       x["circles"][s][x["circle_mask"][s]]) for s in range(n_scenes)]


def positions(engine: Engine, batch: list[SceneInput]) -> list[np.ndarray]:
    return [p.positions for p in engine.predict(batch)]


def shipped_copy(tmp_path: Path, name: str = "sfmgnet") -> Path:
    for path in Path("models").glob(f"{name}.*"):
        if path.suffix in (".onnx", ".json", ".vmfb"):
            shutil.copy(path, tmp_path / path.name)
    return tmp_path / f"{name}.onnx"


@pytest.mark.slow
def test_the_shipped_buckets_serve_one_scene_and_onnxruntime_the_rest():
    # One call at a time, so two scenes share one call (with parallel calls each could be a
    # single-scene call of its own, which the compiled path then serves).
    served = Engine(SHIPPED, warm_up=False, parallel_calls=1)
    reference = Engine(SHIPPED, warm_up=False, compiled=False)
    assert served.compiled.available, served.compiled.reason
    for n_agents, seed in ((1, 0), (7, 1), (20, 2), (32, 3)):
        batch = scenes(n_agents, seed)
        before = served.path_calls["compiled"]
        got, want = positions(served, batch), positions(reference, batch)
        assert served.path_calls["compiled"] == before + 1
        assert np.abs(got[0] - want[0]).max() < 1e-5  # the graph's own numbers (double)
    # Two scenes in one call, more agents or more obstacles than any bucket: ONNX Runtime.
    for batch in (scenes(5, 4, n_scenes=2), scenes(33, 5), scenes(4, 6, segments=24)):
        before = dict(served.path_calls)
        got, want = positions(served, batch), positions(reference, batch)
        assert served.path_calls["compiled"] == before["compiled"]
        assert served.path_calls["onnxruntime"] > before["onnxruntime"]
        assert all(np.array_equal(g, w) for g, w in zip(got, want, strict=True))


@pytest.mark.slow
def test_a_changed_artifact_or_a_missing_runtime_leaves_onnxruntime_alone(tmp_path,
                                                                          monkeypatch):
    model = shipped_copy(tmp_path)
    artifact = next(tmp_path.glob("*.a8.vmfb"))
    data = bytearray(artifact.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one byte changed
    artifact.write_bytes(bytes(data))
    engine = Engine(model, warm_up=False)
    assert not engine.compiled.available and "sha256" in engine.compiled.reason
    assert positions(engine, scenes(3, 7))[0].shape == (3, 12, 2)
    assert engine.path_calls == {"compiled": 0, "onnxruntime": 1}

    shipped = Path("models")
    monkeypatch.setitem(sys.modules, "iree.runtime", None)  # import fails: not installed
    engine = Engine(shipped / "sfmgnet.onnx", warm_up=False)
    assert engine.compiled.reason == "iree-base-runtime is not installed"
    monkeypatch.delitem(sys.modules, "iree.runtime")
    monkeypatch.setattr("platform.machine", lambda: "aarch64")
    engine = Engine(shipped / "sfmgnet.onnx", warm_up=False)
    assert "this machine is aarch64" in engine.compiled.reason
    assert positions(engine, scenes(2, 8))[0].shape == (2, 12, 2)


@pytest.mark.slow
def test_a_bucket_compiled_from_the_graph_predicts_what_the_graph_does(tmp_path):
    """The build step itself (iree-import-onnx, iree-compile) on the fast graph, one bucket."""
    model = shipped_copy(tmp_path, "sfmgnet-fast")
    for stale in tmp_path.glob("*.vmfb"):
        stale.unlink()
    entry = compile_bucket(model, model.with_suffix(".a4.vmfb"), 4, window_steps=29,
                           segments=4, circles=2)
    assert entry["agents"] == 4 and len(entry["sha256"]) == 64
    card_path = model.with_suffix(".json")
    card = json.loads(card_path.read_text())
    card["compiled"] = {**card["compiled"], "buckets": [entry]}
    card_path.write_text(json.dumps(card))
    served = Engine(model, warm_up=False)
    reference = Engine(model, warm_up=False, compiled=False)
    assert [b.agents for b in served.compiled.buckets] == [4]
    for n_agents, seed in ((1, 10), (4, 11)):
        batch = scenes(n_agents, seed, segments=2, circles=1)
        got, want = positions(served, batch), positions(reference, batch)
        assert np.abs(got[0] - want[0]).max() < 1e-5
    assert served.path_calls["compiled"] == 2
    positions(served, scenes(5, 12))  # one agent more than the bucket: ONNX Runtime
    assert served.path_calls["onnxruntime"] == 1


@pytest.mark.parametrize("bad", ["0", "8,x"])
def test_compile_buckets_flag_refuses_bad_counts(bad, capsys):
    from sfmgnet.cli import main

    with pytest.raises(SystemExit):
        main(["export", "--compile-buckets", bad])
    assert "--compile-buckets" in capsys.readouterr().err


def test_thread_counts_follow_the_cpus_the_process_may_use(tmp_path, monkeypatch):
    """A container limited to 2 CPUs on a many-core host sizes its pools for 2."""
    from sfmgnet import cpus as engine_module

    quota = tmp_path / "cpu.max"
    quota.write_text("200000 100000\n")  # 2 CPUs' worth of time per period
    assert engine_module.cpu_quota(quota) == 2.0
    quota.write_text("max 100000\n")
    assert engine_module.cpu_quota(quota) is None
    assert engine_module.cpu_quota(tmp_path / "absent") is None
    monkeypatch.setattr(engine_module, "allowed_cpus", lambda: frozenset(range(64)))
    monkeypatch.setattr(engine_module, "cpu_quota", lambda: 1.5)
    assert engine_module.usable_cpus() == 2
    assert Engine(SHIPPED, warm_up=False).parallel_calls == 2
    monkeypatch.setattr(engine_module, "cpu_quota", lambda: None)
    assert engine_module.usable_cpus() == 64
    assert Engine(SHIPPED, warm_up=False).parallel_calls == 4  # at most 4 (docs/benchmarks.md)


@pytest.mark.parametrize("graph", ["sfmgnet", "sfmgnet-fast"])
def test_every_shipped_artifact_matches_its_card_and_its_measured_parity(graph):
    """make export rebuilds the buckets and measures them; a stale or changed one fails here."""
    from sfmgnet.hashing import file_sha256

    card = json.loads((Path("models") / f"{graph}.json").read_text())
    buckets = card["compiled"]["buckets"]
    assert [b["agents"] for b in buckets] == [8, 16, 24, 32]
    for bucket in buckets:
        assert file_sha256(Path("models") / bucket["file"]) == bucket["sha256"], bucket["file"]
    for check in ("random_compiled", "eth_compiled"):
        row = card["parity"][check]
        assert row["compiled_calls"] > 0
        assert max(row["positions_m"], row["noise_sums_m2"]) <= 1e-4, (check, row)
        assert row["forces_mps2"] <= 1e-2, (check, row)  # sfmgnet export --force-tolerance
