"""The log reader on every MCAP variant, on truncated and broken files."""

from __future__ import annotations

import json

import pytest
from mcap.writer import CompressionType, IndexType

from helpers import META, synthetic_log
from sim.logwriter import write_bag, write_mcap

VARIANTS = {
    "zstd-indexed": {},
    "lz4": {"compression": CompressionType.LZ4},
    "uncompressed-chunks": {"compression": CompressionType.NONE},
    "small-chunks": {"chunk_size": 2048},
    "unchunked": {"use_chunking": False},
    "no-summary-repeats": {"repeat_channels": False, "repeat_schemas": False},
    "no-indexes": {"index_types": IndexType.NONE},
    "no-statistics-no-offsets": {"use_statistics": False, "use_summary_offsets": False},
    "bare": {
        "use_chunking": False,
        "index_types": IndexType.NONE,
        "repeat_channels": False,
        "repeat_schemas": False,
        "use_statistics": False,
        "use_summary_offsets": False,
    },
}


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.slow
def test_every_mcap_variant_reads_the_same(run_cli, tmp_path, variant):
    log = synthetic_log(rpm_rate=2.0)
    ref = tmp_path / "ref.mcap"
    write_mcap(ref, log, META)
    path = tmp_path / f"{variant}.mcap"
    write_mcap(path, log, META, **VARIANTS[variant])
    docs = []
    for p in (ref, path):
        code, out, err = run_cli("analyze", p, "--db", tmp_path / f"{p.stem}.duckdb", "--json")
        assert code == 0, err
        docs.append(json.loads(out))
    assert docs[0]["run"]["topic_counts"] == docs[1]["run"]["topic_counts"]
    assert docs[0]["metrics"] == docs[1]["metrics"]


def test_default_log_is_a_complete_indexed_mcap_with_the_python_writers_messages(tmp_path):
    """The simulator's logs come from foxglove-sdk's writer; they must hold what mcap's own writer
    would have written: the same messages in order, CRCs, chunk and message indexes, statistics,
    schemas with ros2msg text and the provenance metadata."""
    from mcap.reader import make_reader

    log = synthetic_log()
    fast, slow = tmp_path / "fast.mcap", tmp_path / "slow.mcap"
    n = write_mcap(fast, log, META)
    assert write_mcap(slow, log, META, chunk_size=1024 * 1024) == n
    content = []
    for path in (fast, slow):
        with path.open("rb") as fh:
            reader = make_reader(fh, validate_crcs=True)
            summary = reader.get_summary()
            assert reader.get_header().profile == "ros2"
            assert summary.statistics.message_count == n and summary.chunk_indexes
            assert all(s.encoding == "ros2msg" and s.data.strip() for s in summary.schemas.values())
            msgs = [
                (c.topic, m.log_time, m.publish_time, m.data)
                for _, c, m in reader.iter_messages(log_time_order=False)
            ]
            meta = {m.name: m.metadata for m in reader.iter_metadata()}
        content.append((msgs, meta))
    assert content[0] == content[1]
    assert [t for _, t, _, _ in content[0][0]] == sorted(t for _, t, _, _ in content[0][0])


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.6, 0.95, 0.9995])
def test_truncated_mcap_exits_2_or_salvages(run_cli, tmp_path, fraction):
    whole = tmp_path / "whole.mcap"
    n_all = write_mcap(whole, synthetic_log(), META, chunk_size=4096)
    data = whole.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    db = tmp_path / "cut.duckdb"
    code, out, err = run_cli("analyze", cut, "--db", db, "--json")
    assert code == 2
    assert "truncated or corrupt after" in err and "at byte" in err and "--salvage" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    code, out, err = run_cli("analyze", cut, "--db", db, "--json", "--salvage")
    if code == 2:  # nothing readable before the break: said so, never a silent success
        assert "no messages" in err
        return
    assert code == 0, err
    doc = json.loads(out)
    assert doc["run"]["partial"] is True and doc["run"]["partial_reason"]
    assert 0 < doc["run"]["message_count"] <= n_all


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.99])
def test_truncated_bag_exits_2(run_cli, tmp_path, fraction):
    whole = tmp_path / "whole.bag"
    write_bag(whole, synthetic_log(), META)
    data = whole.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: int(len(data) * fraction)])
    code, _, err = run_cli("analyze", cut, "--db", tmp_path / "b.duckdb")
    assert code == 2
    assert "cut.bag" in err and "Traceback" not in err


def test_not_a_log_and_empty_logs(run_cli, tmp_path):
    junk = tmp_path / "notes.mcap"
    junk.write_text("hello")
    code, _, err = run_cli("analyze", junk, "--db", tmp_path / "x.duckdb")
    assert code == 2 and "not a log" in err
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = run_cli("analyze", empty, "--db", tmp_path / "x.duckdb")
    assert code == 2 and "no logs found" in err
    from mcap.writer import Writer

    nothing = tmp_path / "nothing.mcap"
    with open(nothing, "wb") as fh:
        w = Writer(fh)
        w.start()
        w.register_channel("/x", "cdr", 0)
        w.finish()
    code, _, err = run_cli("analyze", nothing, "--db", tmp_path / "x.duckdb")
    assert code == 2 and "no messages" in err and "/x" in err


@pytest.mark.parametrize("fraction", [0.5, 0.9])
@pytest.mark.parametrize("compression", [None, "lz4", "bz2"])
@pytest.mark.slow
def test_salvage_reads_the_intact_chunks_of_a_truncated_bag(run_cli, tmp_path, fraction, compression):
    whole = tmp_path / "whole.bag"
    write_bag(whole, synthetic_log(), META, compression=compression, chunk_bytes=16 * 1024)
    code, out, err = run_cli("analyze", whole, "--db", tmp_path / "w.duckdb", "--json")
    assert code == 0, err
    n_all = json.loads(out)["run"]["message_count"]
    cut = tmp_path / "cut.bag"
    cut.write_bytes(whole.read_bytes()[: int(whole.stat().st_size * fraction)])
    code, _, err = run_cli("analyze", cut, "--db", tmp_path / "a.duckdb")
    assert code == 2 and "--salvage reads its intact chunks" in err
    code, out, err = run_cli("analyze", cut, "--db", tmp_path / "b.duckdb", "--salvage", "--json")
    assert code == 0, err
    run = json.loads(out)["run"]
    assert run["partial"] is True and "intact chunk" in run["partial_reason"]
    assert 0 < run["message_count"] < n_all
