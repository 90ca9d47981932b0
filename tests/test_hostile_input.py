"""Careless and hostile input (issue 14): every user mistake exits 2 with one line, nothing is left
half-written, and `dock simulate` trusts nothing in a trajectory file."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest

from planner_service import DEFAULT_MAP, SCENARIOS_DIR

S1 = SCENARIOS_DIR / "s1.toml"
MAP = json.loads(DEFAULT_MAP.read_text())
RING = [[10.39, 63.43], [10.40, 63.43], [10.40, 63.44], [10.39, 63.43]]


def feature(coords=RING, geometry=True):
    geom = {"type": "Polygon", "coordinates": coords} if coords is not None else {"type": "Polygon"}
    return {"type": "Feature", "geometry": geom if geometry else None, "properties": {"id": "q"}}


def fc(features):
    return {"type": "FeatureCollection", "features": features}


FILES = {
    "prov-list.json": {**MAP, "provenance": ["x"]},
    "prov-str.json": {**MAP, "provenance": "x"},
    "features-5.geojson": fc(5),
    "feature-str.geojson": fc(["a"]),
    "coords-empty.geojson": fc([feature([])]),
    "coords-missing.geojson": fc([feature(None)]),
    "ring-2pt.geojson": fc([feature([[[10.39, 63.43], [10.40, 63.43]]])]),
    "lat-95.geojson": fc([feature([[[10.39, 95.0], [10.40, 63.43], [10.40, 63.44], [10.39, 95.0]]])]),
}


@pytest.fixture
def files(tmp_path):
    for name, doc in FILES.items():
        (tmp_path / name).write_text(json.dumps(doc))
    (tmp_path / "a-folder").mkdir()
    scenario = S1.read_text().replace('map = "../maps/trondheim.json"', f'map = "{DEFAULT_MAP.as_posix()}"')
    (tmp_path / "docking-string.toml").write_text(
        "\n".join('docking = "false"' if ln.startswith("docking") else ln for ln in scenario.splitlines())
    )
    return tmp_path


# (argv with {d} for the test's folder, message fragment)
CASES = [
    (["plan", "--start=", "--goal=1,2,3", "-o", "{d}/x.json"], "--start: expected N,E,HDG"),
    (["map", "info", "{d}/prov-list.json"], "provenance must be an object, got list"),
    (["map", "info", "{d}/prov-str.json"], "provenance must be an object, got str"),
    (["map", "import", "{d}/features-5.geojson", "-o", "{d}/m.json"], "'features' must be a list"),
    (["map", "import", "{d}/feature-str.geojson", "-o", "{d}/m.json"], "feature #0: must be an object"),
    (["map", "import", "{d}/coords-empty.geojson", "-o", "{d}/m.json"], "needs non-empty 'coordinates'"),
    (["map", "import", "{d}/coords-missing.geojson", "-o", "{d}/m.json"], "needs non-empty 'coordinates'"),
    (["map", "import", "{d}/ring-2pt.geojson", "-o", "{d}/m.json"], "a ring needs at least 4 positions"),
    (["map", "import", "{d}/lat-95.geojson", "-o", "{d}/m.json"], "latitude must be in [-90, 90]"),
    (["map", "info", "{d}/coords-empty.geojson"], "needs non-empty 'coordinates'"),
    (
        ["plan", "--map", "{d}/ring-2pt.geojson", "--start=0,0,0", "--goal=5,5,0", "-o", "{d}/x.json"],
        "a ring needs",
    ),
    (["plan", "-s", str(S1), "-o", "{d}/missing/x.json"], "folder {d}/missing does not exist"),
    (["plan", "-s", str(S1), "-o", "{d}/a-folder"], "is a folder, not a file"),
    (["plan", "-s", str(S1), "-o", ""], "needs a file name"),
    (["plan", "-s", str(S1), "-o", "{d}/x.json", "--plot", "{d}/missing/x.png"], "--plot"),
    (["plan", "-s", "{d}/docking-string.toml", "-o", "{d}/x.json"], "docking must be true or false"),
    (["simulate", "{traj}", "-o", "{d}/a-folder"], "is a folder, not a file"),
    (["simulate", "{traj}", "-o", "{d}/x.mcap", "--seed", "-1"], "--seed -1: must be >= 0"),
    (["serve", "--host", "256.1.1.1", "--port", "0"], "--host '256.1.1.1': not an IP address"),
    (["plan", "-s", str(S1), "-o", "{d}/x.json", "--server", "127.0.0.1:1", "--timeout", "0"], "--timeout 0"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(c[0][:3]) for c in CASES])
def test_user_mistakes_exit_2_with_one_line(run_cli, files, s1_traj_file, argv, message):
    fill = {"d": str(files), "traj": str(s1_traj_file)}
    code, _, err = run_cli(*[a.format(**fill) for a in argv])
    assert code == 2, err
    assert message.format(**fill) in err and len(err.strip().splitlines()) == 1, err
    assert (
        not list(files.rglob("*.tmp")) and not (files / "x.json").exists() and not (files / "m.json").exists()
    )


def test_serve_on_a_port_in_use_exits_2(run_cli):
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        code, _, err = run_cli("serve", "--port", str(port), "--workers", "1")
    assert code == 2 and "the port is in use" in err and len(err.strip().splitlines()) == 1


def test_plan_onto_a_symlink_writes_through_it(run_cli, tmp_path):
    target, link = tmp_path / "real.traj.json", tmp_path / "link.traj.json"
    target.write_text("{}")
    link.symlink_to(target)
    code, _, err = run_cli("plan", "-s", S1, "-o", link)
    assert code == 0, err
    assert link.is_symlink() and json.loads(target.read_text())["schema_version"] == 1


def _edited(src: Path, dst: Path, fn) -> Path:
    doc = json.loads(src.read_text())
    fn(doc)
    dst.write_text(json.dumps(doc))
    return dst


def _shift_into_land(doc):
    """The S1 plan moved onto the land nearest its middle; every flag left as it was."""
    from shapely.geometry import Point
    from shapely.ops import nearest_points

    from planner_service.maps import load_map

    harbour = load_map(DEFAULT_MAP)
    mid = doc["states"][len(doc["states"]) // 2]
    p = Point(mid["north"], mid["east"])
    _, q = nearest_points(p, harbour.nearest_polygon(p).shape)
    dn, de = q.x - p.x, q.y - p.y
    for s in doc["states"]:
        s["north"], s["east"] = s["north"] + 1.2 * dn, s["east"] + 1.2 * de


@pytest.mark.parametrize(
    "edit, message",
    [
        (_shift_into_land, "collision"),
        (lambda d: d["states"][10].update(north=d["states"][10]["north"] + 1000.0), "jump"),
        (lambda d: d["states"][10].update(north=1e300), "limit 1e+06 m"),
        (lambda d: d.update(t=[v * 1e5 for v in d["t"]]), "more than the 3600 s a trajectory may"),
        (lambda d: d["solver"].update(converged=False), "the solver did not converge"),
        (lambda d: d["states"][5].update(u=3.0), "bound"),
        (lambda d: d.update(bogus_field=1), "has no field named"),
    ],
    ids=["crosses-land", "teleport", "far-away", "too-long", "unconverged", "over-speed", "unknown-field"],
)
def test_simulate_reverifies_what_it_is_given(run_cli, s1_traj_file, tmp_path, edit, message):
    traj = _edited(s1_traj_file, tmp_path / "e.traj.json", edit)
    out = tmp_path / "x.mcap"
    code, _, err = run_cli("simulate", traj, "-o", out)
    assert code == 2, err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


@pytest.mark.slow
def test_allow_unsafe_flies_it_and_records_every_violation(run_cli, s1_traj_file, tmp_path):
    from mcap.reader import make_reader

    traj = _edited(s1_traj_file, tmp_path / "e.traj.json", _shift_into_land)
    out = tmp_path / "x.mcap"
    code, _, err = run_cli("simulate", traj, "-o", out, "--allow-unsafe", "--extra-time", "0")
    assert code == 0, err
    assert "warning: flying an unsafe plan: collision" in err
    with out.open("rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    recorded = json.loads(meta["dock"]["unsafe_flown"])
    assert recorded and any(p.startswith("collision") for p in recorded)


@pytest.mark.parametrize(
    "folder",
    ["out/o'brien", "out/pq' (FORMAT PARQUET); COPY (SELECT 42 AS injected) TO 'x.csv' (FORMAT CSV); --"],
)
@pytest.mark.slow
def test_export_paths_are_never_sql(run_cli, tmp_path, pushed_log, folder, monkeypatch):
    """A path with quotes goes to exactly that folder; nothing it 'says' is executed."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir(exist_ok=True)
    code, _, err = run_cli(
        "analyze", pushed_log, "--db", tmp_path / "t.duckdb", "--json", "--export-parquet", folder
    )
    assert code == 0, err
    assert sorted((tmp_path / folder).glob("*/run_uuid=*/data.parquet"))
    assert not (tmp_path / "x.csv").exists() and not list(tmp_path.rglob("x.csv"))


@pytest.fixture(scope="module")
def pushed_log(tmp_path_factory, s1_traj_file):
    from dock.cli import main

    out = tmp_path_factory.mktemp("log") / "s1.mcap"
    assert main(["simulate", str(s1_traj_file), "-o", str(out), "--extra-time", "0"]) == 0
    return out


@pytest.mark.parametrize(
    "toml, message",
    [
        ("[thrusters]\nmax_rpm = 0\n", "max_rpm 0: must be a number in (0, 100000] rpm"),
        ("[thrusters]\nmax_rpm = -1000\n", "max_rpm -1000"),
        ('[thrusters]\nmax_rpm = "abc"\n', "max_rpm 'abc'"),
        ("signals = 5\n", "[signals] must be a table, got int"),
    ],
)
def test_topic_map_values_are_checked(run_cli, tmp_path, pushed_log, toml, message):
    tmap = tmp_path / "map.toml"
    tmap.write_text(toml)
    code, _, err = run_cli("analyze", pushed_log, "--db", tmp_path / "t.duckdb", "--topics", tmap)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_a_non_duckdb_file_is_refused_at_once(run_cli, tmp_path, pushed_log):
    import sqlite3

    db = tmp_path / "other.db"
    sqlite3.connect(db).execute("CREATE TABLE a (x)").connection.commit()
    code, _, err = run_cli("analyze", pushed_log, "--db", db)
    assert code == 2 and "not a DuckDB database" in err


@pytest.mark.slow
def test_a_failed_analysis_keeps_nothing(run_cli, tmp_path, pushed_log, monkeypatch):
    """The run and its metrics are stored in one transaction: a failure after ingesting leaves no run."""
    import analytics.pipeline
    from analytics.ingest import connect, run_sql

    def broken(*args, **kwargs):
        raise RuntimeError("the analysis broke")

    db = tmp_path / "t.duckdb"
    monkeypatch.setattr(analytics.pipeline, "analyze_run", broken)
    code, _, err = run_cli("analyze", pushed_log, "--db", db)
    assert code == 1 and "the analysis broke" in err
    con = connect(db, read_only=True)
    assert run_sql(con, "SELECT count(*) FROM runs")[0][0] == 0
    assert run_sql(con, "SELECT count(*) FROM metrics")[0][0] == 0
    con.close()
    monkeypatch.undo()
    code, out, err = run_cli("analyze", pushed_log, "--db", db, "--json")
    assert code == 0 and json.loads(out)["run"]["new"] is True  # not "already in the database"


def _mixed_log(path: Path, mode: str) -> Path:
    """A log with one good topic and one that cannot be decoded (written with the mcap library)."""
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        text, _ = store.generate_msgdef("std_msgs/msg/Float64", ros_version=2)
        good = w.register_channel(
            topic="/good",
            message_encoding="cdr",
            schema_id=w.register_schema(name="std_msgs/msg/Float64", encoding="ros2msg", data=text.encode()),
        )
        schema = {
            "protobuf": ("foo.Bar", "protobuf", b"\x00\x01", "protobuf"),
            "json": (None, None, None, "json"),
            "garbled": ("pkg/msg/Odd", "ros2msg", b"float64 x\nnot a valid ### line\n", "cdr"),
            "empty-schema": ("pkg/msg/Nothing", "ros2msg", b"", "cdr"),
        }[mode]
        sid = w.register_schema(name=schema[0], encoding=schema[1], data=schema[2]) if schema[0] else 0
        bad = w.register_channel(topic="/bad", message_encoding=schema[3], schema_id=sid)
        for k in range(10):
            ns = 10**18 + k * 10**8
            msg = store.types["std_msgs/msg/Float64"](data=float(k))
            w.add_message(
                good,
                log_time=ns,
                publish_time=ns,
                data=bytes(store.serialize_cdr(msg, "std_msgs/msg/Float64")),
            )
            w.add_message(bad, log_time=ns, publish_time=ns, data=b'{"a": 1}')
        w.finish()
    return path


@pytest.mark.parametrize("mode", ["protobuf", "json", "garbled", "empty-schema"])
def test_undecodable_topics_are_skipped_and_listed(run_cli, tmp_path, mode):
    log = _mixed_log(tmp_path / f"{mode}.mcap", mode)
    code, out, err = run_cli("analyze", log, "--db", tmp_path / "m.duckdb", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert list(doc["skipped_topics"]) == ["/bad"] and doc["skipped_topics"]["/bad"]
    assert doc["run"]["topic_counts"]["/good"] == 10


# --- bit rot: chunk and data-section CRCs (issue 15 item 1) -----------------------------------------

GOLDEN_S1 = Path(__file__).parent / "golden" / "s1-ocp.mcap"


def _copy_log(src: Path, dst: Path, extras=None, **writer_options) -> None:
    """Copy a log message by message, in log-time order, through the mcap Writer (which writes every
    CRC); after each message also write the (log time, data) pairs extras(topic, log_time, data)
    returns, on the same channel."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(src, "rb") as fh, open(dst, "wb") as out:
        w = Writer(out, **writer_options)
        w.start()
        schemas, channels = {}, {}
        for schema, channel, msg in make_reader(fh).iter_messages(log_time_order=True):
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            w.add_message(
                channels[channel.id], log_time=msg.log_time, data=msg.data, publish_time=msg.log_time
            )
            for t, data in extras(channel.topic, msg.log_time, msg.data) if extras else ():
                w.add_message(channels[channel.id], log_time=t, data=data, publish_time=t)
        w.finish()


def _rechunked(src: Path, dst: Path, compression: str) -> list[tuple[int, int]]:
    """Copy a log into small chunks; returns each chunk's (start, end) byte range."""
    from mcap import records
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType

    _copy_log(src, dst, chunk_size=8192, compression=CompressionType[compression])
    spans, at = [], 8
    with open(dst, "rb") as fh:
        for rec in StreamReader(fh, emit_chunks=True).records:
            if isinstance(rec, records.Chunk):
                spans.append((at, fh.tell()))
            at = fh.tell()
    return spans


@pytest.mark.parametrize("compression", ["NONE", "ZSTD"])
@pytest.mark.slow
def test_a_flipped_byte_inside_a_chunk_is_exit_2_naming_it_or_skipped_under_salvage(
    run_cli, tmp_path, compression
):
    log = tmp_path / "rot.mcap"
    spans = _rechunked(GOLDEN_S1, log, compression)
    assert len(spans) > 5
    start, end = spans[3]
    data = bytearray(log.read_bytes())
    data[(start + end) // 2] ^= 0x40  # one bit, in the middle of chunk 3's (compressed) data
    log.write_bytes(bytes(data))

    code, _, err = run_cli("analyze", log, "--db", tmp_path / "a.duckdb")
    assert code == 2
    assert "CRC check failed" in err and f"chunk at byte {start}" in err
    assert len(err.strip().splitlines()) == 1
    code, out, err = run_cli("analyze", log, "--db", tmp_path / "b.duckdb", "--salvage", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["run"]["partial"] is True and "corrupt chunks skipped" in doc["run"]["partial_reason"]
    intact = run_cli("analyze", GOLDEN_S1, "--db", tmp_path / "c.duckdb", "--json")
    full = json.loads(intact[1])["run"]["message_count"]
    assert 0 < doc["run"]["message_count"] < full  # one chunk's messages left out, the rest kept


# --- time order: stamps that go back or repeat (issue 15 item 5) ----------------------------------


@pytest.mark.slow
def test_stamps_that_go_back_or_repeat_are_counted_and_kept_out_of_the_metrics(run_cli, tmp_path):
    from mcap.reader import make_reader

    with open(GOLDEN_S1, "rb") as fh:
        t0 = make_reader(fh).get_summary().statistics.message_start_time
    nav = ("/navigation/pose", "/navigation/twist_body")
    s = 10**9
    held: dict[str, list] = {t: [] for t in nav}
    replayed = dict.fromkeys(nav, 0)

    def replay(topic, t, data):  # a recorder replays 20 s of pose and twist 60 s late, old stamps
        if topic not in nav:
            return []
        if t0 + 20 * s <= t < t0 + 40 * s:
            held[topic].append((t, data))
        if t >= t0 + 80 * s and held[topic]:
            out, held[topic] = held[topic], []
            replayed[topic] += len(out)
            return out
        return []

    _copy_log(GOLDEN_S1, tmp_path / "back.mcap", replay)
    _copy_log(GOLDEN_S1, tmp_path / "dup.mcap", lambda topic, t, data: [(t, data)] if topic in nav else [])
    runs = {}
    for name, log in (
        ("golden", GOLDEN_S1),
        ("back", tmp_path / "back.mcap"),
        ("dup", tmp_path / "dup.mcap"),
    ):
        code, out, err = run_cli("analyze", log, "--db", tmp_path / f"{name}.duckdb", "--json")
        assert code == 0, err
        runs[name] = json.loads(out)
    assert runs["golden"]["time_anomalies"] == {}
    back = runs["back"]["time_anomalies"]
    assert all(back[t]["backwards"] == replayed[t] > 0 for t in nav)
    assert back["/navigation/pose"]["max_step_back_s"] == pytest.approx(60.0, abs=0.2)
    assert runs["dup"]["time_anomalies"]["/navigation/pose"]["duplicates"] > 0
    for name in ("back", "dup"):  # what goes back is dropped, a repeat collapses: the golden metrics
        for key, value in runs["golden"]["metrics"].items():
            if isinstance(value, float):
                assert runs[name]["metrics"][key] == pytest.approx(value, rel=1e-9, abs=1e-12), (name, key)
    code, out, err = run_cli("analyze", tmp_path / "back.mcap", "--db", tmp_path / "w.duckdb")
    assert code == 0 and "stamped earlier than one before them" in " ".join((out + err).split())
