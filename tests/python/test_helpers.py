"""Fast unit tests of the gcs-scripts helpers: no binaries, no network."""

import json
import math
import struct

import pytest

import marqlink
import mission
from marqlink import MarqError, mavlink


# ------------------------------------------------------------------------------------------ frames


def test_enu_ned_swap_xy_and_negate_z():
    # The paper's target 1 m above home is NED z = -1; its eval start (2, 0, 0) ENU is 2 m east.
    assert marqlink.enu_to_ned(0, 0, 1) == (0, 0, -1)
    assert marqlink.enu_to_ned(2, 0, 0) == (0, 2, 0)
    assert marqlink.ned_to_enu(1, 2, -3) == (2, 1, 3)


@pytest.mark.parametrize("p", [(0.3, -1.2, 0.7), (-5, 4, -2), (0, 0, 0)])
def test_enu_ned_round_trip(p):
    assert marqlink.ned_to_enu(*marqlink.enu_to_ned(*p)) == pytest.approx(p)
    assert marqlink.enu_to_ned(*marqlink.ned_to_enu(*p)) == pytest.approx(p)


def test_float32_rounding_is_what_the_wire_carries():
    assert marqlink.as_float32(0.1) != 0.1
    assert marqlink.as_float32(0.1) == struct.unpack("<f", struct.pack("<f", 0.1))[0]
    assert marqlink._same(marqlink.as_float32(0.8), marqlink.as_float32(0.8))
    assert not marqlink._same(0.5, marqlink.as_float32(0.8))


# -------------------------------------------------------------------------------------------- tlog


def test_tlog_record_is_big_endian_microseconds_then_frame():
    rec = marqlink.encode_record(0x0006628B217CFBFD, b"\xfd\x09")
    assert rec[:8] == bytes.fromhex("0006628b217cfbfd")
    assert rec[8:] == b"\xfd\x09"


def _frames(mav):
    """A few MAVLink 2 frames from a vehicle (1/1), packed by pymavlink."""
    msgs = [
        mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 129, 4, 4),
        mav.local_position_ned_encode(1234, 0.5, -0.25, -1.0, 0.1, 0, 0),
        mav.param_value_encode(b"SER_W", 0.75, mavlink.MAV_PARAM_TYPE_REAL32, 10, 0),
        mav.command_ack_encode(400, 0),
    ]
    return [m.pack(mav) for m in msgs]


def test_tlog_round_trip_through_pymavlink(tmp_path):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = _frames(mav)
    path = tmp_path / "t.tlog"
    w = marqlink.TlogWriter(str(path))
    t0 = 1_797_199_562_079_229
    for i, f in enumerate(frames):
        w.write(f, t0 + 1000 * i)
    w.close()
    assert path.stat().st_size == sum(8 + len(f) for f in frames)
    got = marqlink.read_tlog(str(path))
    assert [m.get_type() for m in got] == ["HEARTBEAT", "LOCAL_POSITION_NED", "PARAM_VALUE", "COMMAND_ACK"]
    assert [bytes(m.get_msgbuf()) for m in got] == frames
    # pymavlink keeps the timestamp (its reader may use the 2 low bits as a link number).
    for i, m in enumerate(got):
        assert m._timestamp == pytest.approx((t0 + 1000 * i) / 1e6, abs=1e-5)
    assert got[1].x == pytest.approx(0.5) and got[1].z == pytest.approx(-1.0)
    assert got[2].param_id == "SER_W" and got[2].param_value == pytest.approx(0.75)
    assert all(m.get_srcSystem() == 1 for m in got)


def test_tlog_reader_filters_types_and_reports_missing_files(tmp_path):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    path = tmp_path / "t.tlog"
    path.write_bytes(b"".join(marqlink.encode_record(10**15 + i, f) for i, f in enumerate(_frames(mav))))
    assert [m.get_type() for m in marqlink.read_tlog(str(path), ["PARAM_VALUE"])] == ["PARAM_VALUE"]
    with pytest.raises(MarqError, match="no such file"):
        marqlink.read_tlog(str(tmp_path / "missing.tlog"))
    (tmp_path / "empty.tlog").write_bytes(b"")
    assert marqlink.read_tlog(str(tmp_path / "empty.tlog")) == []


def test_tlog_writer_reports_an_unwritable_path_in_one_line(tmp_path):
    with pytest.raises(MarqError, match="cannot write"):
        marqlink.TlogWriter(str(tmp_path / "no" / "such" / "dir.tlog"))


def test_plot_extract_computes_distance_to_the_active_goal(tmp_path):
    import plot_tlog

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    t0 = 10**15
    recs = [
        mav.heartbeat_encode(2, 0, 129, 4, 4),
        mav.local_position_ned_encode(0, 0, 0, 0, 0, 0, 0),
        mav.position_target_local_ned_encode(10, 1, 3576, 0, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.local_position_ned_encode(20, 0, 0, -0.5, 0, 0, 0),
        mav.param_value_encode(b"SER_W", 0.25, 9, 10, 0),
        mav.local_position_ned_encode(40, 0, 0, -1.0, 0, 0, 0),
        mav.heartbeat_encode(2, 0, 129, 4, 4),
        mav.heartbeat_encode(2, 0, 1, 9, 3),  # landed: LAND, disarmed
        mav.local_position_ned_encode(60, 0, 0, 0, 0, 0, 0),
    ]
    path = tmp_path / "p.tlog"
    path.write_bytes(b"".join(marqlink.encode_record(t0 + 10_000 * i, m.pack(mav))
                              for i, m in enumerate(recs)))
    d = plot_tlog.extract(str(path))
    assert len(d["pos"]) == 4 and d["goal"].tolist() == [[0, 0, -1]]
    assert math.isnan(d["dist"][0])  # before any goal
    assert d["dist"][1:3].tolist() == pytest.approx([0.5, 0.0])
    assert math.isnan(d["dist"][3])  # on the ground again, the old goal means nothing
    assert d["ser_w"].tolist() == [0.25]
    out = tmp_path / "p.png"
    plot_tlog.plot(d, str(out), enu=True, clock="vehicle", title="t", tolerance=0.1)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------------------- missions


def test_mission_list_and_mapping_forms_normalise_to_ned():
    m = mission.validate_mission([{"goto": [1, 2, -1]}, {"ser_w": 0.3}, {"land": True}])
    assert m["frame"] == "ned"
    assert [s["action"] for s in m["steps"]] == ["goto", "ser_w", "land"]
    assert m["steps"][0]["value"] == (1.0, 2.0, -1.0)
    assert m["steps"][0]["tolerance"] == 0.10
    assert m["steps"][0]["name"] == "waypoint 1"
    m = mission.validate_mission({"frame": "enu", "tolerance": 0.05,
                                  "steps": [{"goto": [1, 2, 1], "name": "a"},
                                            {"goto": [0, 0, 1], "tolerance": 0.2},
                                            {"param": {"ARR_TOL": 0.05}}]})
    assert m["steps"][0]["value"] == (2.0, 1.0, -1.0)  # ENU (1, 2, 1) → NED (2, 1, -1)
    assert m["steps"][0]["name"] == "a" and m["steps"][0]["tolerance"] == 0.05
    assert m["steps"][1]["tolerance"] == 0.2 and m["steps"][1]["name"] == "waypoint 2"
    assert m["steps"][2]["value"] == {"ARR_TOL": 0.05}


@pytest.mark.parametrize("data, message", [
    (None, "empty file"),
    ("goto", "must be a list of steps"),
    ([], "no steps"),
    ({"frame": "enu"}, "no 'steps'"),
    ({"steps": {"goto": [0, 0, 1]}}, "'steps' must be a list"),
    ({"steps": [], "speed": 1}, "unknown key 'speed'"),
    ({"frame": "xyz", "steps": [{"land": True}]}, "frame must be"),
    ({"tolerance": -1, "steps": [{"land": True}]}, "tolerance must be a positive"),
    ([[0, 0, 1]], "step 1: must be a mapping"),
    ([{"goto": [0, 0, 1]}, {"fly": [0, 0, 1]}], "step 2: unknown key 'fly'"),
    ([{"name": "x"}], "step 1: needs exactly one of goto, ser_w, param, land, got none"),
    ([{"goto": [0, 0, 1], "ser_w": 0.5}], "got goto, ser_w"),
    ([{"goto": [0, 0]}], "goto needs three finite numbers"),
    ([{"goto": [0, 0, "1"]}], "goto needs three finite numbers"),
    ([{"goto": [0, 0, float("nan")]}], "goto needs three finite numbers"),
    ([{"goto": [0, True, 1]}], "goto needs three finite numbers"),
    ([{"ser_w": 1.5}], "ser_w must be a number in [0, 1]"),
    ([{"ser_w": -0.1}], "ser_w must be a number in [0, 1]"),
    ([{"ser_w": "high"}], "ser_w must be a number"),
    ([{"ser_w": 0.5, "tolerance": 0.1}], "tolerance only applies to goto"),
    ([{"goto": [0, 0, 1], "tolerance": 0}], "tolerance must be a positive"),
    ([{"param": {}}], "param needs a mapping"),
    ([{"param": {"A_VERY_LONG_PARAMETER": 1}}], "must be 1-16 characters"),
    ([{"param": {"SER_W": None}}], "needs a finite number"),
    ([{"land": "yes"}], "land takes true"),
    ([{"goto": [0, 0, 1], "name": 3}], "name must be a string"),
])
def test_mission_validation_errors_are_one_line_and_name_the_step(data, message):
    with pytest.raises(MarqError) as e:
        mission.validate_mission(data, "m.json")
    text = str(e.value)
    assert message in text, text
    assert text.startswith("m.json")
    assert "\n" not in text
    assert e.value.code == 2


def test_mission_files_json_and_yaml(tmp_path):
    (tmp_path / "m.json").write_text(json.dumps({"frame": "enu", "steps": [{"goto": [0, 0, 1]}]}))
    assert mission.load_mission(str(tmp_path / "m.json"))["steps"][0]["value"] == (0, 0, -1)
    (tmp_path / "m.yaml").write_text("frame: enu\nsteps:\n  - goto: [0, 0, 1]\n  - ser_w: 0.2\n")
    assert len(mission.load_mission(str(tmp_path / "m.yaml"))["steps"]) == 2
    (tmp_path / "bad.json").write_text('[{"goto": [0, 0, 1]},]')
    with pytest.raises(MarqError, match=r"bad.json: not valid JSON at line 1"):
        mission.load_mission(str(tmp_path / "bad.json"))
    (tmp_path / "bad.yml").write_text("steps:\n  - goto: [0, 0\n")
    with pytest.raises(MarqError, match=r"bad.yml: not valid YAML at line"):
        mission.load_mission(str(tmp_path / "bad.yml"))
    with pytest.raises(MarqError, match="missing.yaml: No such file"):
        mission.load_mission(str(tmp_path / "missing.yaml"))
