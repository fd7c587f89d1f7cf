"""`reach report` on a small fake tree: right numbers, bold best, scipy-equal p-values, `—` for
missing models, booktabs LaTeX, byte-identical reruns, nothing written on bad input, the CLI."""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from reach.geometry.cameras import PinholeCamera
from reach.io.capture import (
    Calibration,
    ChestCameraCalib,
    ChestRig,
    MarkerBoard,
    RoomCameraCalib,
    StrobeInfo,
    SubjectInfo,
    TakeInfo,
    write_capture_metadata,
)
from reach.io.video import VideoWriter
from reach.report import figures as FG
from reach.report import tables as T
from reach.report.run import ReportInputError, write_report

W, H, FPS, N_VIDEO = 64, 48, 10.0, 12
K = [[60.0, 0.0, 32.0], [0.0, 60.0, 24.0], [0.0, 0.0, 1.0]]
METRICS = ("pa_mpjpe_mm", "joint_angle_deg", "mpjpe_mm", "global_orient_deg", "wrist_mm", "accel_mm_s2")
# name -> (mean PA-MPJPE of its per-clip values, mean joint angle); wilor, arcticnet_sf, body2hands,
# no_multiview, no_autoregressive, no_ray_embedding are never "evaluated"
MODELS = {
    "reach_net": (10.0, 11.0),
    "hamer": (13.0, 15.0),
    "arcticnet_lstm": (11.0, 12.5),
    "mean_pose": (16.0, 20.0),
    "no_body": (10.6, 11.4),
    "cross_room": (12.0, 13.0),
}
TAKE = "t000"
F_FRAMES = 10


def look_at(center, target):
    c = np.asarray(center, float)
    z = np.asarray(target, float) - c
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ c


def write_capture(root: Path) -> list[RoomCameraCalib]:
    """A valid 2-camera take in the capture layout (tiny videos of a gradient)."""
    room = {}
    for i, ang in enumerate((0.0, 1.6)):
        R, t = look_at([2.5 * math.cos(ang), 2.5 * math.sin(ang), 2.4], [0, 0, 1.0])
        room[f"cam{i:02d}"] = RoomCameraCalib(f"cam{i:02d}", W, H, K, [0.0] * 5, R, t)
    chest = {s: ChestCameraCalib(s, W, H, K, [0.0] * 4) for s in ("left", "right")}
    rig = ChestRig(np.eye(3), [-0.12, 0.0, 0.0])
    h = 0.075
    markers = MarkerBoard("DICT_4X4_50", 0.15, {3: [[-h, -h, 2.5], [h, -h, 2.5], [h, h, 2.5], [-h, h, 2.5]]})
    write_capture_metadata(
        root,
        Calibration(room, chest, rig, markers),
        TakeInfo(TAKE, "living_b", "s01", FPS, StrobeInfo(3, 3, 0.1, 0.5), ("wipe_table",)),
        SubjectInfo("s01", 1.72, 0.185, 0.085),
    )
    ramp = np.tile(np.linspace(0, 255, W, dtype=np.uint8)[None, :, None], (H, 1, 3))
    for video in [root / "room" / f"{c}.mp4" for c in room] + [root / "chest" / f"{s}.mp4" for s in chest]:
        with VideoWriter(video, FPS) as w:
            for k in range(N_VIDEO):
                w.write(np.roll(ramp, 3 * k, axis=1))
    return list(room.values())


def hands(F: int, rng) -> np.ndarray:
    """(F, 2, 21, 3) world joints: two hands ~0.4 m apart near (0, 0, 1) m."""
    base = rng.normal(0, 0.03, (1, 1, 21, 3)) + np.array([0.0, 0.0, 1.0])
    side = np.array([[-0.2, 0.0, 0.0], [0.2, 0.0, 0.0]])[None, :, None, :]
    drift = np.linspace(0, 0.1, F)[:, None, None, None] * np.array([1.0, 0.5, 0.0])
    return base + side + drift


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("report_tree")
    rng = np.random.default_rng(0)
    metrics, ev = root / "metrics", root / "eval"
    metrics.mkdir()
    clips = {}
    for k, (name, (pa, ja)) in enumerate(MODELS.items()):
        n_clips = 12 + 3 * k  # unequal sizes
        clip = pd.DataFrame(
            {
                "take": [f"t{i % 2:03d}" for i in range(n_clips)],
                "clip": np.arange(n_clips),
                "n": 30,
                "distance_m": rng.uniform(3, 9, n_clips),
            }
        )
        for m in METRICS:
            clip[m] = rng.normal(
                pa if m == "pa_mpjpe_mm" else ja if m == "joint_angle_deg" else 50.0, 1.0 + 0.3 * k, n_clips
            )
        clip.loc[0, "joint_angle_deg"] = np.nan  # NaNs are dropped by the test
        clips[name] = clip
        if name != "cross_room":
            (ev / name).mkdir(parents=True)
            clip.to_parquet(ev / name / "per_clip.parquet")
        d = {"n_samples": 30 * n_clips, "n_clips": n_clips, "wrist_share": 1.0}
        for m in METRICS:
            d[m] = float(clip[m].mean())
            d[f"{m}_std"] = float(clip[m].std())
            d[f"{m}_median"] = float(clip[m].median())
        for b, v in (("near", None), ("medium", pa + 0.1 * k), ("distant", pa + 1.0)):
            for m in ("pa_mpjpe_mm", "joint_angle_deg"):
                d[f"{m}_{b}"] = v
            d[f"n_{b}"] = 0 if v is None else 100 + k
        (metrics / f"{name}.json").write_text(json.dumps(d))
    frames = pd.DataFrame(
        {
            "take": ["t000"] * 6 + ["t001"] * 4,
            "subject": "s01",
            "room": ["living_b"] * 6 + ["living_a"] * 4,
            "ref_frame": np.arange(10),
            "time_ref": np.arange(10) / FPS,
            "hand": ["left", "right"] * 5,
            "distance_m": 5.0,
            "bin": "medium",
        }
    )
    for m in METRICS:
        frames[m] = np.arange(10, dtype=float) + (1.0 if m == "pa_mpjpe_mm" else 2.0)
    frames.to_parquet(ev / "reach_net" / "per_frame.parquet")
    frames.assign(pa_mpjpe_mm=frames["pa_mpjpe_mm"] + 0.5).to_parquet(ev / "mean_pose" / "per_frame.parquet")
    (metrics / "arctic.json").write_text(
        json.dumps({"mpjpe_ra_mm": 26.4, "mpjpe_ra_mm_std": 3.0, "n_frames": 120, "n_sequences": 2})
    )
    (metrics / "annotation.json").write_text(
        json.dumps(
            {
                "annotation_mpjpe_mm": 30.6,
                "annotation_pa_mpjpe_mm": 11.3,
                "chest_cameras_not_posed": 2,
                "manual_frames": 33,
            }
        )
    )
    cams = write_capture(root / "captures" / TAKE)
    truth = hands(F_FRAMES, rng)
    seg = np.full((F_FRAMES, 2, 2), 40.0)
    seg[3:6, :, 1] = 0.0  # right hand occluded in both views at frames 3-5
    seg[7, 0, 0] = 0.5  # left hand nearly hidden in one view at frame 7
    common = dict(
        ref_frame=np.arange(F_FRAMES),
        time_ref=np.arange(F_FRAMES) / FPS,
        camera_names=np.array([c.camera_id for c in cams]),
        video_frame=np.stack([np.arange(F_FRAMES), np.arange(F_FRAMES) + 1], 1),
        gt_joints=truth,
        view_ok=np.ones((F_FRAMES, 2), bool),
        hand_seg_px=seg,
    )
    for name, views, noise, world in (
        ("reach_net", [[0, 1]], 0.01, True),
        ("hamer", [[0], [1]], 0.03, False),
        ("arcticnet_lstm", [[1], [0]], 0.02, True),
    ):
        V = len(views)
        joints = truth[None] + rng.normal(0, noise, (V,) + truth.shape)
        rel = joints - joints[..., :1, :]
        if not world:
            joints[:] = np.nan
        (ev / name / "predictions").mkdir(parents=True)
        np.savez(
            ev / name / "predictions" / f"{TAKE}.npz", views=np.array(views), joints=joints, joints_rel=rel, **common
        )
    for run, n in (("s1", 5), ("s2", 4), ("no_body_s2", 2)):
        d = root / "train" / run / "plots" / "metrics"
        d.mkdir(parents=True)
        (d / "loss_total.tsv").write_text(
            "step\tloss_total\n" + "".join(f"{10 * i}\t{2.0 / (i + 1)}\n" for i in range(n))
        )
        (d / "val_loss.tsv").write_text("step\tval_loss\n" + "".join(f"{20 * i}\t{1.0 / (i + 1)}\n" for i in range(2)))
    (root / "twin_stats.json").write_text(
        json.dumps(
            {
                "subjects": 3,
                "takes": 3,
                "rooms": 2,
                "room_frames": 240,
                "chest_frames": 120,
                "hand_px_near_lt4m_count": 10,
                "hand_px_near_lt4m_p10": 12.0,
                "hand_px_near_lt4m_p50": 16.0,
                "hand_px_near_lt4m_p90": 20.0,
                "hand_px_at_4m_p50": 38.5,
                "test_share_near_lt4m": 0.25,
                "test_share_medium_4to8m": 0.7,
                "test_share_distant_gt8m": 0.05,
                "occluded_left_cam0": 0.25,
                "occluded_right_cam0": 0.5,
            }
        )
    )
    (root / "tokens").mkdir()
    (root / "tokens" / "manifest.json").write_text(
        json.dumps(
            {
                "labels": "annotations",
                "splits": {"s01": "test", "s02": "train", "s03": "val"},
                "parts": {
                    "test/living_b": {"rows": 20, "takes": 1, "views_ok": 15},
                    "train/living_a": {"rows": 40, "takes": 1, "views_ok": 40},
                },
            }
        )
    )
    return root, clips, cams, truth


def run(root: Path, out: Path, **kw) -> dict:
    return write_report(
        root / "metrics",
        root / "eval",
        root / "captures",
        root / "train",
        root / "twin_stats.json",
        root / "tokens" / "manifest.json",
        out / "tables",
        out / "figures",
        out / "README.md",
        **kw,
    )


@pytest.fixture(scope="module")
def report(tree, tmp_path_factory):
    root = tree[0]
    out = tmp_path_factory.mktemp("report_out")
    return out, run(root, out)


def read_csv(path: Path) -> list[dict]:
    return list(csv.DictReader(io.StringIO(path.read_text())))


def md_row(path: Path, label: str) -> list[str]:
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == label:
            return cells
    raise AssertionError(f"no row {label!r} in {path}")


def test_all_outputs_written(report):
    out, r = report
    names = {p.name for p in (out / "tables").iterdir()}
    for t in ("baselines", "distance", "ablations", "generalisation", "annotation_accuracy", "dataset"):
        assert {f"{t}.md", f"{t}.tex", f"{t}.csv"} <= names
    for f in ("qualitative", "trajectory", "curves"):
        data = (out / "figures" / f"{f}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) < 300_000
    assert (out / "README.md").is_file() and not list(out.rglob(".*"))  # no temp files left


def test_baselines_numbers_bold_and_p_values(tree, report):
    root, clips, _, _ = tree
    out, _ = report
    md = out / "tables" / "baselines.md"
    ours = md_row(md, "REACH-Net (ours)")
    full = json.loads((root / "metrics" / "reach_net.json").read_text())
    assert ours[1] == f"**{full['pa_mpjpe_mm']:.2f}**" and ours[2] == f"**{full['joint_angle_deg']:.2f}**"
    hamer = json.loads((root / "metrics" / "hamer.json").read_text())
    assert md_row(md, "HaMeR")[1] == f"{hamer['pa_mpjpe_mm']:.2f}"
    rows = {r["Method"]: r for r in read_csv(out / "tables" / "baselines.csv")}
    for label, name in (("HaMeR", "hamer"), ("ArcticNet-LSTM", "arcticnet_lstm"), ("Mean pose (trivial)", "mean_pose")):
        for col, m in (("p (PA)", "pa_mpjpe_mm"), ("p (angles)", "joint_angle_deg")):
            a, b = clips["reach_net"][m].dropna(), clips[name][m].dropna()
            ref = sps.ttest_ind(a, b, equal_var=False, alternative="less").pvalue
            assert float(rows[label][col]) == pytest.approx(ref, rel=1e-9)
            assert md_row(md, label)[3 if m == "pa_mpjpe_mm" else 4] == T.fmt_p(ref)
    assert float(rows["REACH-Net (ours)"]["PA-MPJPE (mm)"]) == pytest.approx(full["pa_mpjpe_mm"], rel=1e-9)
    assert rows["REACH-Net (ours)"]["p (PA)"] == ""  # the reference row has no p-value


def test_placement_table_numbers_and_p_values(tree, report):
    """MPJPE, orientation and the wrist's median from each model's metrics, REACH-Net's MPJPE
    p-values equal to scipy's on the per-clip means, the missing mark for a model not evaluated,
    and the README's sentence quoting REACH-Net's and the mean pose's numbers."""
    root, clips, _, _ = tree
    out, _ = report
    md = out / "tables" / "placement.md"
    rows = {r["Method"]: r for r in read_csv(out / "tables" / "placement.csv")}
    for label, name in (("REACH-Net (ours)", "reach_net"), ("HaMeR", "hamer"), ("Mean pose (trivial)", "mean_pose")):
        m = json.loads((root / "metrics" / f"{name}.json").read_text())
        assert float(rows[label]["MPJPE (mm)"]) == pytest.approx(m["mpjpe_mm"], rel=1e-9)
        assert float(rows[label]["Orientation (deg)"]) == pytest.approx(m["global_orient_deg"], rel=1e-9)
        assert float(rows[label]["Wrist, median (mm)"]) == pytest.approx(m["wrist_mm_median"], rel=1e-9)
        if name != "reach_net":
            a, b = clips["reach_net"]["mpjpe_mm"], clips[name]["mpjpe_mm"]
            ref = sps.ttest_ind(a, b, equal_var=False, alternative="less").pvalue
            assert float(rows[label]["p (MPJPE)"]) == pytest.approx(ref, rel=1e-9)
    assert rows["REACH-Net (ours)"]["p (MPJPE)"] == ""
    assert md_row(md, "WiLoR")[1:] == [T.MISSING] * 4
    no_body = json.loads((root / "metrics" / "no_body.json").read_text())
    assert float(rows["w/o body pose"]["Orientation (deg)"]) == pytest.approx(no_body["global_orient_deg"], rel=1e-9)
    assert md_row(md, "w/o multiview")[1:] == [T.MISSING] * 4
    assert list(rows)[-len(T.ABLATIONS) :] == [label for _, label in T.ABLATIONS]
    full = json.loads((root / "metrics" / "reach_net.json").read_text())
    readme = (out / "README.md").read_text()
    assert "## Hands in the world" in readme and f"{full['mpjpe_mm']:.2f} mm MPJPE" in readme


def test_missing_models_show_dash_and_are_listed(report):
    out, r = report
    assert md_row(out / "tables" / "baselines.md", "WiLoR")[1:] == [T.MISSING] * 4
    assert md_row(out / "tables" / "ablations.md", "w/o multiview")[1:] == [T.MISSING] * 4
    assert read_csv(out / "tables" / "baselines.csv")[1]["PA-MPJPE (mm)"] == ""
    readme = (out / "README.md").read_text()
    assert "## Missing inputs" in readme and "wilor.json" in readme
    assert any("wilor.json" in w for w in r["warnings"])


def test_distance_and_ablations(tree, report):
    root, clips, _, _ = tree
    out, _ = report
    row = md_row(out / "tables" / "distance.md", "REACH-Net (ours)")
    assert row[1:4] == [T.MISSING, "**10.00**", "**11.00**"] and row[4:] == ["0", "100", "100"]
    full = json.loads((root / "metrics" / "reach_net.json").read_text())
    ab = md_row(out / "tables" / "ablations.md", "Full model (ours)")
    assert ab[1] == f"**{full['pa_mpjpe_mm']:.2f}** ± {full['pa_mpjpe_mm_std']:.2f}"
    nb = {r["Variant"]: r for r in read_csv(out / "tables" / "ablations.csv")}["w/o body pose"]
    ref = sps.ttest_ind(
        clips["reach_net"]["pa_mpjpe_mm"], clips["no_body"]["pa_mpjpe_mm"], equal_var=False, alternative="less"
    ).pvalue
    assert float(nb["p (PA)"]) == pytest.approx(ref, rel=1e-9)
    no_body = json.loads((root / "metrics" / "no_body.json").read_text())
    assert float(nb["PA-MPJPE (mm) std"]) == pytest.approx(no_body["pa_mpjpe_mm_std"], rel=1e-9)


def test_generalisation_restricts_the_full_model_to_the_room(tree, report):
    root, _, _, _ = tree
    out, _ = report
    rows = read_csv(out / "tables" / "generalisation.csv")
    assert float(rows[0]["PA-MPJPE (mm)"]) == pytest.approx(np.mean(np.arange(6) + 1.0))  # living_b rows only
    assert rows[0]["Samples"] == "6"
    cross = json.loads((root / "metrics" / "cross_room.json").read_text())
    assert float(rows[1]["Joint angles (deg)"]) == pytest.approx(cross["joint_angle_deg"], rel=1e-9)
    assert float(rows[2]["MPJPE-RA (mm)"]) == 26.4 and rows[3]["MPJPE-RA (mm)"] == ""  # no mean-pose key
    assert md_row(out / "tables" / "generalisation.md", "ARCTIC: mean pose (reference)")[3] == T.MISSING
    assert md_row(out / "tables" / "generalisation.md", "ARCTIC zero-shot: REACH-Net")[1:3] == [T.MISSING, ""]


def test_latex_is_booktabs_and_escaped(report):
    out, _ = report
    tex = (out / "tables" / "generalisation.tex").read_text()
    assert tex.index(r"\toprule") < tex.index(r"\midrule") < tex.index(r"\bottomrule")
    assert r"living\_b" in tex and "living_b" not in tex.replace(r"living\_b", "")
    base = (out / "tables" / "baselines.tex").read_text()
    assert r"\textbf{" in base and base.count(r"\midrule") == 4  # header + 3 group rules
    assert "—" not in base and "---" in base


def test_per_take_table_is_the_mean_per_take_and_hand(report):
    """REACH-Net's per-frame PA-MPJPE is 1, 2, …, 10 over (t000 left, right, left, …; t001 …): its
    cells are the naive means per take and hand; the mean pose lies 0.5 mm above it; a method
    without per-frame errors shows the missing mark; the header names the take's activity."""
    out, _ = report
    table = out / "tables" / "per_take.md"
    header = table.read_text().splitlines()[0]
    assert "t000 (wipe_table), left" in header and "t001, right" in header
    cells = md_row(table, "REACH-Net (ours)")[1:]
    assert [c.strip("*") for c in cells] == ["3.00", "4.00", "8.00", "9.00"]
    assert md_row(table, "Mean pose (trivial)")[1:] == ["3.50", "4.50", "8.50", "9.50"]
    assert md_row(table, "HaMeR")[1:] == [T.MISSING] * 4


def test_annotation_and_dataset_tables(report):
    out, _ = report
    ann = out / "tables" / "annotation_accuracy.md"
    assert md_row(ann, "Chest cameras not posed (no markers seen)")[1] == "2"
    assert md_row(ann, "Annotation MPJPE / PA-MPJPE vs truth (mm)")[1] == "30.60 / 11.30"
    assert md_row(ann, "Chest camera ATE, frames the annotation uses (mm)")[1] == T.MISSING
    ds = out / "tables" / "dataset.md"
    assert md_row(ds, "Rooms")[1] == "2 (living_a, living_b)"
    assert md_row(ds, "Room cameras per take")[1] == "2"
    assert md_row(ds, "Recorded duration (s, all takes)")[1] == f"{N_VIDEO / FPS:.1f}"
    assert md_row(ds, "Split test: subjects / takes / views (person found)")[1] == "1 / 1 / 20 (75.0 %)"
    assert md_row(ds, "Hand size in room views at 4 m / 8 m (px, median; the paper: about 40 / 20)")[1] == (
        f"38.5 / {T.MISSING}"
    )
    assert md_row(ds, "Test hand-frames per distance bin (near / medium / distant, share)")[1] == "0.25 / 0.70 / 0.05"


def test_figures_and_readme_describe_what_they_show(report):
    out, _ = report
    readme = (out / "README.md").read_text()
    assert "(tables/baselines.tex)" in readme and "![qualitative](figures/qualitative.png)" in readme
    assert md_row(out / "README.md", "REACH-Net (ours)")  # the baselines table is embedded
    # frames 3-5 hide the right hand in both views; 7 nearly hides the left one in cam00
    m = re.search(r"reference frames ([\d, ]+) \(chosen", readme)
    assert m and {int(x) for x in m.group(1).split(", ")} <= {3, 4, 5, 7}
    assert "right wrist" in readme and "0.30–0.50 s" in readme
    assert "ArcticNet-LSTM" in readme.split("World trajectory")[1]  # the baseline with world wrists
    assert "final total loss: s1 0.4, s2 0.5, no_body_s2 1." in readme  # s1, s2 first, then by name


def test_curve_groups():
    from reach.report.run import _curve_group

    assert [_curve_group(r) for r in ("s1", "cross_room_s2", "hamer", "no_ray_embedding_s1", "perception")] == [
        "REACH-Net",
        "REACH-Net",
        "Baselines",
        "Ablations",
        "Other runs",
    ]


def test_rerun_is_byte_identical(tree, report, tmp_path):
    out, _ = report
    first = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    run(tree[0], out)
    second = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    assert first == second


def test_bad_input_writes_nothing(tree, tmp_path):
    root = tmp_path / "tree"
    import shutil

    shutil.copytree(tree[0], root)
    (root / "metrics" / "hamer.json").write_text("{not json")
    with pytest.raises(ReportInputError, match="hamer.json: not valid JSON"):
        run(root, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_formatting():
    assert [T.fmt_p(p) for p in (0.0223, 0.5, 0.99999, 1.234e-5, 0.001, None, float("nan"))] == [
        "0.0223",
        "0.500",
        "1.00",
        "1.23e-05",
        "0.00100",
        T.MISSING,
        T.MISSING,
    ]
    assert T.fmt_num(14.474) == "14.47" and T.fmt_num(None) == T.MISSING
    assert T.tex_escape("a_b & 5% ± c") == r"a\_b \& 5\% $\pm$ c"
    t = T.Table(
        "x",
        "c",
        (T.Column("m", "M", "text"), T.Column("v", "V", best=True), T.Column("p", "p", "p")),
        ({"m": "a", "v": 2.0, "p": 3e-7}, {"m": "b", "v": 1.0, "p": T.NA}, {"m": "c", "v": None, "p": None}),
    )
    assert T.to_markdown(t).splitlines()[2:] == ["| a | 2.00 | 3.00e-07 |", "| b | **1.00** |  |", "| c | — | — |"]
    assert r"$3.00\times10^{-7}$" in T.to_latex(t)
    assert T.to_csv(t).splitlines() == ["M,V,p", "a,2,3e-07", "b,1,", "c,,"]


def test_choose_frames_and_occlusion():
    F = 12
    gt = np.zeros((F, 2, 21, 3))
    gt[0] = np.nan  # no truth: never chosen
    seg = np.full((F, 3, 2), 50.0)
    seg[0, :, :] = 0.0
    seg[4, 1, 0] = 2.0
    seg[9, 2, 1] = 1.0
    seg[5, 0, 0] = 0.0  # camera 0 is not an input view
    vf = np.zeros((F, 3), int)
    assert FG.choose_frames(gt, seg, np.ones((F, 3), bool), vf, [1, 2], k=2) == [4, 9]
    occ = FG.occluded_mask(np.ones((F, 3), bool), seg, [1, 2], min_px=1.5)
    assert occ[:, 1].tolist() == [True] + [False] * 11 and occ[9, 1] == False  # noqa: E712  (cam 1 sees it)
    assert FG.runs(np.array([0, 1, 1, 0, 1], bool)) == [(1, 3), (4, 5)]
    valid = np.ones((F, 2), bool)
    occluded = np.zeros((F, 2), bool)
    occluded[2:5, 1] = occluded[7:8, 0] = True
    assert FG.pick_occlusion(occluded, valid) == (1, 2, 5)
    assert FG.pick_occlusion(np.ones((F, 2), bool), valid) is None  # never visible: no before/after


def test_qualitative_png_from_plain_arrays(tree):
    _, _, cams, truth = tree
    cameras = [c.to_camera() for c in cams]
    assert isinstance(cameras[0], PinholeCamera)
    imgs = [[np.full((H, W, 3), 90, np.uint8), None] for _ in range(2)]
    png = FG.qualitative_png(
        imgs, cameras, ["cam00", "cam01"], {"A": (truth[:2], np.zeros((2, 2), bool))}, truth[:2], ["f0", "f1"]
    )
    assert png[:4] == b"\x89PNG"
    uv = FG.project_hands(cameras[0], truth[0])
    assert uv.shape == (2, 21, 2) and np.isfinite(uv).all()
    x0, y0, x1, y1 = FG.crop_box(uv, W, H)
    assert x0 <= uv[..., 0].min() and x1 >= uv[..., 0].max() and y0 <= uv[..., 1].min() and y1 >= uv[..., 1].max()
    with pytest.raises(ValueError, match="qualitative_png"):
        FG.qualitative_png(imgs, cameras, ["a", "b"], {}, truth[:3], ["f0", "f1"])


def test_cli(tree, tmp_path):
    from typer.testing import CliRunner

    from reach.cli import app

    runner = CliRunner()
    res = runner.invoke(app, ["report", "--help"])
    assert res.exit_code == 0 and "--take" in res.output
    root, out = tree[0], tmp_path
    args = [
        "report",
        "--metrics",
        str(root / "metrics"),
        "--eval",
        str(root / "eval"),
        "--captures",
        str(root / "captures"),
        "--curves",
        str(root / "train"),
        "--twin-stats",
        str(root / "twin_stats.json"),
        "--tokens",
        str(root / "tokens"),
        "--tables",
        str(out / "tables"),
        "--figures",
        str(out / "figures"),
        "--readme",
        str(out / "README.md"),
        "--take",
        TAKE,
        "--frames",
        "2",
    ]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "report: 24 table files" in res.output and (out / "tables" / "baselines.tex").is_file()
    res = runner.invoke(app, args[:-4] + ["--take", "nope"])  # no predictions of that take: placeholders
    assert res.exit_code == 0 and "Qualitative results: not drawn" in (out / "README.md").read_text()
