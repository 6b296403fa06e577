"""bimanus.open and Dataset: frames and their schemas, manifest, stats, verify, pair,
scene, export and shake, each against an independent reading."""

import json
import re
import shutil
import struct

import numpy as np
import polars as pl
import pytest
import trimesh

import bimanus
from conftest import SEED, cli

F32, F64, U32 = pl.Float32, pl.Float64, pl.UInt32

# Columns every table must have, with their polars types (docs/output.md).
SCHEMAS = {
    "objects": {"object_id": pl.String, "object": pl.String},
    "grasps": {
        "grasp_id": pl.String,
        "object_id": pl.String,
        "side": pl.String,
        "palm_position_m": pl.Array(F32, 3),
        "palm_orientation_xyzw": pl.Array(F32, 4),
        "joint_values_rad": pl.List(F32),
        "shape_complementarity": F32,
        "method": pl.String,
        "enclosed_count": U32,
        "object": pl.String,
    },
    "contacts": {
        "object_id": pl.String,
        "grasp_id": pl.String,
        "position_m": pl.Array(F64, 3),
        "normal_inward": pl.Array(F64, 3),
        "object": pl.String,
    },
    "enclosed_points": {"object_id": pl.String, "grasp_id": pl.String, "object": pl.String},
    "pairs": {
        "pair_id": pl.String,
        "object_id": pl.String,
        "right_grasp_id": pl.String,
        "left_grasp_id": pl.String,
        "score": F64,
        "shake_tested": pl.Boolean,
        "shake_passed": pl.Boolean,
        "object": pl.String,
    },
}


@pytest.mark.parametrize("table", sorted(SCHEMAS))
def test_frames_are_lazy_with_the_documented_schema(py_dataset, table):
    frame = getattr(py_dataset, table)()
    assert isinstance(frame, pl.LazyFrame)
    schema = frame.collect_schema()
    for column, dtype in SCHEMAS[table].items():
        assert column in schema, f"{table}: no column `{column}`"
        assert schema[column] == dtype, f"{table}.{column}: {schema[column]}, expected {dtype}"
    rows = frame.collect()
    assert rows.height > 0
    assert (rows["object"] == rows["object_id"]).all()
    # The same rows as pyarrow reads from the files themselves.
    import pyarrow.dataset as pads

    direct = pads.dataset(py_dataset.path / table, format="parquet", partitioning="hive").to_table()
    assert direct.num_rows == rows.height
    assert rows.collect_schema().names()[:-1] == [c for c in direct.column_names if c != "object"]
    assert isinstance(rows.to_pandas().shape, tuple)


def test_manifest_and_stats_match_the_cli(py_dataset):
    m = py_dataset.manifest
    assert isinstance(m, dict) and m["finished"] and m["seed"] == SEED
    assert sorted(m["objects"]) == ["bowl", "box", "cylinder"]
    assert m == json.loads((py_dataset.path / "manifest.json").read_text())
    stats = py_dataset.stats()
    assert stats == json.loads(cli("stats", "--json", py_dataset.path).stdout)
    assert stats["complete"] and stats["pairs"] == py_dataset.pairs().collect().height
    assert stats["grasps"] == py_dataset.grasps().collect().height


def test_a_damaged_manifest_raises_naming_the_file(py_dataset, copy_of):
    out = copy_of(py_dataset)
    # A merged dataset's manifest is read alone: a stray shard manifest does not matter.
    (out / "manifest-shard-1-of-2.json").write_text("{")
    assert bimanus.open(out).manifest == json.loads((out / "manifest.json").read_text())
    (out / "manifest.json").write_text('{"seed": "seven"}')
    with pytest.raises(bimanus.BimanusError, match="manifest.json"):
        bimanus.open(out).manifest


def test_a_cli_dataset_opens(cli_dataset, py_dataset):
    ds = bimanus.open(cli_dataset)
    assert ds.summary is None
    key = ["pair_id"]
    assert ds.pairs().sort(key).collect().equals(py_dataset.pairs().sort(key).collect())


def test_a_compacted_dataset_reads_the_same(py_dataset, copy_of):
    out = copy_of(py_dataset)
    cli("compact", out)
    assert (out / "_compaction.json").is_file()
    ds = bimanus.open(out)
    for table in ("pairs", "grasps", "contacts"):
        key = ["object", "grasp_id"] if table == "contacts" else None
        a = getattr(ds, table)().collect()
        b = getattr(py_dataset, table)().collect()
        if key is None:
            key = ["pair_id"] if table == "pairs" else ["grasp_id"]
            assert a.sort(key).equals(b.sort(key)), table
        else:
            assert a.height == b.height, table
    assert ds.verify() == {}
    assert ds.stats()["pairs"] == py_dataset.stats()["pairs"]


def test_an_object_id_of_digits_stays_text(tmp_path):
    """`object=0001/` is the text 0001, not the integer 1, before and after compaction."""
    objects = tmp_path / "objects"
    objects.mkdir()
    shutil.copy(bimanus.data.objects() / "box.obj", objects / "0001.obj")
    schedule = {"sample_points": {"points_per_side": 6}, "shake_test": {"enabled": False}}
    ds = bimanus.run(objects, "rh8d", tmp_path / "out", schedule=schedule, progress=False)
    assert ds.grasps().select("object").unique().collect()["object"].to_list() == ["0001"]
    cli("compact", ds.path)
    assert bimanus.open(ds.path).grasps().select("object").unique().collect()["object"].to_list() == ["0001"]


def test_verify_catches_a_flipped_byte(py_dataset, copy_of):
    out = copy_of(py_dataset)
    assert bimanus.open(out).verify() == {}
    victim = out / "grasps" / "object=box" / "part-0.parquet"
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0x01
    victim.write_bytes(bytes(data))
    damaged = bimanus.open(out).verify()
    assert list(damaged) == ["box"], damaged
    assert "SHA-256" in damaged["box"] or "sha" in damaged["box"].lower(), damaged


def test_frames_leave_out_an_object_without_its_completion_marker(py_dataset, copy_of):
    # A writer killed between its tables and its marker leaves files but no marker.
    out = copy_of(py_dataset)
    (out / "_complete" / "box.json").unlink()
    ds = bimanus.open(out)
    for frame in (ds.objects(), ds.grasps(), ds.pairs()):
        objects = set(frame.select("object").collect()["object"])
        assert "box" not in objects and objects, objects


def test_pair_matches_a_manual_join(py_dataset, stable_pair):
    p = py_dataset.pair(stable_pair)
    obj = stable_pair.split("/")[0]
    pairs, grasps, contacts = (pl.scan_parquet(str(py_dataset.path / t / "**/*.parquet"), hive_partitioning=True)
                               for t in ("pairs", "grasps", "contacts"))
    row = pairs.filter(pl.col("pair_id") == stable_pair).collect()
    assert row.height == 1
    joined = (row.lazy()
              .join(grasps.select("grasp_id", "joint_values_rad", "palm_position_m", "palm_orientation_xyzw"),
                    left_on="right_grasp_id", right_on="grasp_id")
              .join(grasps.select("grasp_id", "joint_values_rad", "palm_position_m", "palm_orientation_xyzw"),
                    left_on="left_grasp_id", right_on="grasp_id", suffix="_left")
              .collect().row(0, named=True))
    assert p.object_id == obj and p.pair_id == stable_pair
    assert p.score == pytest.approx(joined["score"], abs=0) and p.shake_passed
    np.testing.assert_array_equal(p.joint_values("right"), np.asarray(joined["joint_values_rad"], np.float32))
    np.testing.assert_array_equal(p.joint_values("left"), np.asarray(joined["joint_values_rad_left"], np.float32))
    pos, quat = p.palm_pose("left")
    np.testing.assert_array_equal(pos, np.asarray(joined["palm_position_m_left"], np.float32))
    np.testing.assert_array_equal(quat, np.asarray(joined["palm_orientation_xyzw_left"], np.float32))
    assert p.metrics["score"] == joined["score"] and p.metrics["sigma_min"] == joined["sigma_min"]
    assert p.shake["passed"] is True and p.shake["headroom"] == joined["shake_headroom"]
    for side, grasp_id in (("right", joined["right_grasp_id"]), ("left", joined["left_grasp_id"])):
        manual = contacts.filter(pl.col("grasp_id") == grasp_id).collect()
        got = p.contacts(side)
        assert isinstance(got["position_m"], np.ndarray) and got["position_m"].shape == (manual.height, 3)
        np.testing.assert_array_equal(got["position_m"], np.asarray(manual["position_m"].to_list()))
        np.testing.assert_array_equal(got["normal_inward"], np.asarray(manual["normal_inward"].to_list()))
    assert len(p.right_contacts["position_m"]) == joined["contacts_right"]
    assert len(p.left_contacts["position_m"]) == joined["contacts_left"]
    with pytest.raises(KeyError):
        py_dataset.pair(f"{obj}/R9999-L9999")
    with pytest.raises(KeyError):
        py_dataset.pair("no-slash")


def glb_json(data: bytes) -> dict:
    """The JSON chunk of a GLB file, read without trimesh."""
    assert data[:4] == b"glTF"
    length = struct.unpack("<I", data[12:16])[0]
    return json.loads(data[20 : 20 + length])


SCENE_MESHES = ["object", "right_hand", "left_hand", "contacts", "contact_normals", "torque_force_arrow"]


def test_scene_has_the_object_both_hands_and_the_contacts(py_dataset, stable_pair):
    scene = py_dataset.scene(stable_pair)
    assert isinstance(scene, trimesh.Scene)
    assert sorted(scene.geometry) == sorted(SCENE_MESHES)
    gltf = glb_json(py_dataset.scene_glb(stable_pair))
    assert len(gltf["meshes"]) == len(scene.geometry) == 6
    p = py_dataset.pair(stable_pair)
    n_contacts = len(p.right_contacts["position_m"]) + len(p.left_contacts["position_m"])
    per_contact = len(scene.geometry["contacts"].vertices) / n_contacts
    assert per_contact == int(per_contact) and per_contact >= 4, per_contact
    # Both hands are the same URDF mirrored: the same mesh size.
    assert len(scene.geometry["right_hand"].vertices) == len(scene.geometry["left_hand"].vertices) > 100
    obj = trimesh.load(bimanus.data.objects() / f"{p.object_id}.obj", force="mesh")
    assert len(scene.geometry["object"].faces) == len(obj.faces)


def test_export_glb_and_mjcf_read_back(py_dataset, stable_pair, tmp_path):
    import mujoco

    [glb] = py_dataset.export(stable_pair, tmp_path / "pair.glb")
    assert glb.read_bytes() == py_dataset.scene_glb(stable_pair)
    cli("export", "--pair", stable_pair, py_dataset.path, "-o", tmp_path / "cli.glb")
    assert glb.read_bytes() == (tmp_path / "cli.glb").read_bytes()
    back = trimesh.load_scene(glb)
    assert sorted(back.geometry) == sorted(SCENE_MESHES)

    xml, protocol = py_dataset.export(stable_pair, tmp_path / "pair.xml", format="mjcf")
    assert protocol.name == "pair.protocol.json" and json.loads(protocol.read_text())
    model = mujoco.MjModel.from_xml_path(str(xml))
    said = cli("export", "--pair", stable_pair, py_dataset.path, "--format", "mjcf", "-o", tmp_path / "cli.xml").stderr
    joints, servos = map(int, re.search(r"\((\d+) joints, (\d+) servos\)", said).groups())
    assert model.nu == servos > 0
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    assert len(free) == 3, "a free joint each for the object and the two hands"
    assert model.njnt - len(free) == joints
    assert xml.read_text() == (tmp_path / "cli.xml").read_text()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    with pytest.raises(ValueError, match="format"):
        py_dataset.export(stable_pair, tmp_path / "x.obj", format="obj")


def test_shake_verdict_equals_the_pairs_table(py_dataset, stable_pair):
    pairs = py_dataset.pairs().filter(pl.col("shake_tested")).collect()
    failing = pairs.filter(~pl.col("shake_passed")).sort("pair_id")["pair_id"][0]
    for pair_id in (stable_pair, failing):
        recorded = pairs.filter(pl.col("pair_id") == pair_id).row(0, named=True)
        run = py_dataset.shake(pair_id)
        assert run.passed == recorded["shake_passed"] == run.recorded_passed, pair_id
        assert run.max_translation_m == pytest.approx(recorded["shake_max_translation_m"], rel=1e-5, abs=1e-7)
        assert run.trace.columns[:4] == ["phase", "time_s", "slip_m", "slip_rad"]
        assert run.trace.height > 2 and run.bodies > 2
        assert [ph["name"] for ph in run.phases][0] == "settle"
    assert py_dataset.shake(stable_pair, trace=False).trace is None


def test_open_refuses_what_is_not_a_dataset(tmp_path):
    with pytest.raises(bimanus.BimanusError, match="not a directory"):
        bimanus.open(tmp_path / "none")
    empty = bimanus.open(tmp_path)
    with pytest.raises(bimanus.BimanusError, match="no Parquet files"):
        empty.pairs()
    with pytest.raises(bimanus.BimanusError):
        empty.stats()
