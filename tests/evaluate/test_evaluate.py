import json
import math

import numpy as np
import pytest

from text2room.camera import Intrinsics, View, look_at
from text2room.evaluate import (
    ClipScorer,
    InceptionScorer,
    MetricUnavailable,
    best_scale_about,
    evaluate_run,
    format_table,
    geometry_metrics,
    hole_ratio,
    inception_score_from_probs,
    novel_view_metrics,
    psnr,
    random_views_inside,
    room_free_point_sampler,
    sample_surface,
    scale_mesh_about,
    ssim,
    stretched_face_ratio,
)
from text2room.mesh import Mesh, box_mesh
from text2room.method.render import MeshRenderer


def grid_plane(size=2.0, cells=20, y=0.0):
    """Square in the plane y = const, ``cells`` x ``cells`` quads, normal +y."""
    t = np.linspace(-size / 2, size / 2, cells + 1)
    x, z = np.meshgrid(t, t, indexing="ij")
    v = np.stack([x.ravel(), np.full(x.size, y), z.ravel()], -1)
    idx = np.arange((cells + 1) ** 2).reshape(cells + 1, cells + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, d, c], -1), np.stack([a, c, b], -1)])
    return Mesh(v, np.full((len(v), 3), 0.5), faces)


ROOM_LO, ROOM_HI = np.array([-2.0, 0.0, -2.0]), np.array([2.0, 3.0, 2.0])


def colored_room():
    m = box_mesh(ROOM_LO, ROOM_HI, inward=True)
    rng = np.random.default_rng(0)
    return Mesh(m.vertices, rng.random((m.n_vertices, 3)), m.faces)


# ---------------------------------------------------------------------------- sampling / geometry


def test_sample_surface_uniform_by_area():
    # two unit squares side by side, the right one split into many faces: points land by area, not by face
    left = grid_plane(1.0, 1)
    right = grid_plane(1.0, 8)
    right = Mesh(right.vertices + [1.0, 0, 0], right.colors, right.faces)
    m = Mesh.concatenate([left, right])
    pts = sample_surface(m, 20000, np.random.default_rng(0))
    assert pts.shape == (20000, 3)
    assert np.allclose(pts[:, 1], 0)
    assert abs((pts[:, 0] > 0.5).mean() - 0.5) < 0.02
    assert pts[:, 0].min() >= -0.5 and pts[:, 0].max() <= 1.5
    with pytest.raises(ValueError):
        sample_surface(Mesh(), 10, 0)


def test_identical_meshes_are_perfect():
    room = colored_room()
    g = geometry_metrics(room, room.copy(), n_points=20000, thresholds=(0.01, 0.05))
    assert g["chamfer_l1"] <= 1e-6 and g["accuracy"] <= 1e-6 and g["completeness"] <= 1e-6
    assert g["fscore@0.05"] == 1.0 and g["fscore@0.01"] == 1.0
    assert g["precision@0.05"] == 1.0 and g["recall@0.05"] == 1.0


def test_shifted_plane_distances_are_the_offset():
    d = 0.03
    ref = grid_plane(2.0, 10, y=0.0)
    pred = grid_plane(2.0, 13, y=d)  # another triangulation of the same square, lifted by d
    g = geometry_metrics(pred, ref, n_points=20000, thresholds=(0.01, 0.05))
    # exact point-to-triangle distances: every point lies straight above / below the other square
    assert g["accuracy"] == pytest.approx(d, abs=2e-5)
    assert g["completeness"] == pytest.approx(d, abs=2e-5)
    assert g["chamfer_l1"] == pytest.approx(d, abs=2e-5)
    assert g["fscore@0.05"] == 1.0
    assert g["fscore@0.01"] == 0.0


def test_best_scale_recovers_a_scaled_copy():
    ref = colored_room()
    c = np.array([0.4, 1.5, -0.3])
    s0 = 1.25
    pred = scale_mesh_about(ref, c, s0)
    s = best_scale_about(pred, ref, c, n_points=10000)
    assert s == pytest.approx(1 / s0, rel=0.01)
    g = geometry_metrics(pred, ref, n_points=10000, center=c)
    assert g["scale"] == pytest.approx(1 / s0, rel=0.01)
    assert g["chamfer_l1"] > 0.1
    assert g["chamfer_l1_scaled"] < 0.01
    assert g["fscore@0.05_scaled"] > 0.95


# ---------------------------------------------------------------------------- views and holes


def test_closed_room_has_no_holes():
    room = colored_room()
    views = random_views_inside(room, n=12, intrinsics=Intrinsics.from_fov(55, 48, 48), seed=1)
    assert len(views) == 12
    for v in views:
        assert np.all(v.center > ROOM_LO + 0.3) and np.all(v.center < ROOM_HI - 0.3)
    assert hole_ratio(room, views) == 0.0


def test_missing_wall_hole_ratio_matches_analytic_fraction():
    room = colored_room()
    centroids = room.vertices[room.faces].mean(1)
    open_room = room.remove_faces(np.isclose(centroids[:, 2], ROOM_LO[2]))  # no wall at z = -2
    K = Intrinsics.from_fov(55, 64, 64)
    eye = np.array([0.0, 1.5, 1.5])
    view = View(K, look_at(eye, eye + [0, 0, -1]))
    # rays (x', y', 1) reach the plane z = -2 at distance 3.5; the wall spans |x| <= 2, |y - 1.5| <= 1.5,
    # and 3.5 tan(27.5°) < 2, so exactly the rows with |y'| < 1.5 / 3.5 look through the missing wall
    rows = (np.arange(K.height) + 0.5 - K.cy) / K.fy
    expected = float((np.abs(rows) < 1.5 / 3.5).mean())
    assert 0.5 < expected < 1.0
    assert hole_ratio(open_room, [view]) == pytest.approx(expected, abs=1e-9)
    assert hole_ratio(MeshRenderer(room), [view]) == 0.0


def test_random_views_from_sampler_and_room_dict():
    K = Intrinsics.from_fov(55, 16, 16)
    views = random_views_inside(lambda n, rng: np.tile([1.0, 2.0, 3.0], (n, 1)), n=50, intrinsics=K, seed=0)
    assert all(np.allclose(v.center, [1, 2, 3]) for v in views)
    pitches = np.degrees(np.arcsin([v.forward[1] for v in views]))
    assert pitches.min() >= -30 - 1e-6 and pitches.max() <= 30 + 1e-6 and pitches.std() > 5
    room = {"floor_y": 0.0, "ceiling_y": 3.0, "footprint": [[0, 0], [4, 0], [4, 4], [2, 4], [2, 2], [0, 2]]}
    views = random_views_inside(room, n=40, intrinsics=K, seed=3)
    c = np.array([v.center for v in views])
    assert np.all((c[:, 1] > 0.3) & (c[:, 1] < 2.7))
    in_l = ((c[:, 0] > 0.3) & (c[:, 0] < 3.7) & (c[:, 2] > 0.3) & (c[:, 2] < 1.7)) | (
        (c[:, 0] > 2.3) & (c[:, 0] < 3.7) & (c[:, 2] > 0.3) & (c[:, 2] < 3.7))
    assert in_l.all()
    pts = room_free_point_sampler(0, 3, [[0, 0], [1, 0], [1, 1]], margin=0.1)(100, np.random.default_rng(0))
    assert pts.shape == (100, 3)


# ---------------------------------------------------------------------------- stretched faces


def test_stretched_face_ratio():
    plane = grid_plane(1.0, 10)  # edges 0.1 and diagonals 0.141
    assert stretched_face_ratio(plane, edge_threshold=0.15) == 0.0
    assert stretched_face_ratio(plane, edge_threshold=0.12) == 1.0  # every triangle has a diagonal
    fine = grid_plane(1.0, 20)  # edges 0.05, diagonals 0.0707
    long = Mesh([[0, 0, 0], [1, 0, 0], [0, 0, 1]], np.zeros((3, 3)), [[0, 2, 1]])
    m = Mesh.concatenate([fine, long, long])
    assert stretched_face_ratio(m) == pytest.approx(2 / (fine.n_faces + 2))
    # grazing-angle part: faces whose view direction is perpendicular to the normal count too
    dirs = np.tile([0.0, 1.0, 0.0], (fine.n_faces, 1))
    assert stretched_face_ratio(fine, view_dirs=dirs) == 0.0
    dirs[:10] = [1.0, 0.05, 0.0]
    assert stretched_face_ratio(fine, view_dirs=dirs) == pytest.approx(10 / fine.n_faces)


# ---------------------------------------------------------------------------- image metrics


def test_psnr_known_values():
    rng = np.random.default_rng(0)
    a = rng.random((32, 32, 3)).astype(np.float32)
    assert psnr(a, a) == math.inf
    b = a + rng.normal(0, 0.05, a.shape)
    mse = float(((a.astype(np.float64) - b) ** 2).mean())
    assert psnr(a, b) == pytest.approx(10 * math.log10(1 / mse), rel=1e-9)
    mask = np.zeros((32, 32), bool)
    mask[:, :16] = True
    b2 = a.copy()
    b2[:, 16:] = 0  # differs only outside the mask
    assert psnr(a, b2, mask=mask) == math.inf
    assert psnr(np.zeros((4, 4)), np.full((4, 4), 0.1)) == pytest.approx(20.0)


def test_ssim_known_values():
    rng = np.random.default_rng(0)
    a = rng.random((40, 40, 3))
    assert ssim(a, a) == pytest.approx(1.0)
    noisy = np.clip(a + rng.normal(0, 0.2, a.shape), 0, 1)
    assert 0 < ssim(a, noisy) < 0.9
    assert ssim(a, noisy) == pytest.approx(ssim(noisy, a))
    # constant images: only the luminance term remains
    C1 = 0.01**2
    expect = (2 * 0.3 * 0.6 + C1) / (0.3**2 + 0.6**2 + C1)
    assert ssim(np.full((20, 20), 0.3), np.full((20, 20), 0.6)) == pytest.approx(expect)


def test_novel_view_metrics_identical_and_different():
    room = colored_room()
    views = random_views_inside(room, n=3, intrinsics=Intrinsics.from_fov(55, 32, 32), seed=0)
    same = novel_view_metrics(room, room.copy(), views)
    assert same["psnr"] == 100.0 and same["ssim"] == pytest.approx(1.0) and same["depth_l1"] == 0.0
    other = Mesh(room.vertices, 1 - room.colors, room.faces)
    diff = novel_view_metrics(other, room, views)
    assert diff["psnr"] < 30 and diff["ssim"] < 1.0


# ---------------------------------------------------------------------------- model scores


def _tiny_clip(path):
    import torch
    from transformers import CLIPConfig, CLIPImageProcessor, CLIPModel, CLIPTokenizer

    letters = "abcdefghijklmnopqrstuvwxyz"
    vocab = {c: i for i, c in enumerate(letters)}
    vocab.update({c + "</w>": len(letters) + i for i, c in enumerate(letters)})
    for merged in ("ro", "oo</w>"):  # BPE merges need their results in the vocabulary
        vocab[merged] = len(vocab)
    vocab["<|startoftext|>"], vocab["<|endoftext|>"] = len(vocab), len(vocab) + 1
    tok = CLIPTokenizer(vocab=vocab, merges=[("r", "o"), ("o", "o</w>")])  # transformers >= 5: vocab=, merges=
    room_tokens = tok.convert_ids_to_tokens(tok("room").input_ids)
    assert room_tokens == ["<|startoftext|>", "ro", "o", "m</w>", "<|endoftext|>"]
    eos, bos = vocab["<|endoftext|>"], vocab["<|startoftext|>"]
    torch.manual_seed(0)
    cfg = CLIPConfig(
        text_config=dict(vocab_size=len(vocab) + 2, hidden_size=16, intermediate_size=32, num_hidden_layers=1,
                         num_attention_heads=2, max_position_embeddings=77, bos_token_id=bos, eos_token_id=eos,
                         pad_token_id=eos),
        vision_config=dict(image_size=32, patch_size=8, hidden_size=16, intermediate_size=32, num_hidden_layers=1,
                           num_attention_heads=2),
        projection_dim=8,
    )
    CLIPModel(cfg).save_pretrained(path)
    tok.save_pretrained(path)
    CLIPImageProcessor(size={"shortest_edge": 32}, crop_size={"height": 32, "width": 32}).save_pretrained(path)
    return str(path)


@pytest.fixture(scope="module")
def tiny_clip(tmp_path_factory):
    pytest.importorskip("transformers")
    return _tiny_clip(tmp_path_factory.mktemp("clip"))


def test_clip_scorer_with_tiny_model(tiny_clip):
    scorer = ClipScorer(tiny_clip)
    rng = np.random.default_rng(0)
    images = [rng.random((40, 48, 3)).astype(np.float32) for _ in range(3)]
    s = scorer.score(images, "a cozy living room")
    # independently: CLIPModel's own forward, whose logits are logit_scale · cos(image, text)
    import torch
    from transformers import AutoImageProcessor, AutoTokenizer, CLIPModel

    model = CLIPModel.from_pretrained(tiny_clip).eval()
    ids = AutoTokenizer.from_pretrained(tiny_clip)(["a cozy living room"], return_tensors="pt")["input_ids"]
    pixels = AutoImageProcessor.from_pretrained(tiny_clip)(
        images=[(im * 255).round().astype(np.uint8) for im in images], return_tensors="pt")["pixel_values"]
    with torch.no_grad():
        out = model(input_ids=ids, pixel_values=pixels)
        cos = out.logits_per_image[:, 0] / model.logit_scale.exp()
    assert s == pytest.approx(100 * float(cos.mean()), abs=1e-4)
    assert scorer.score(images, "a cozy living room") == pytest.approx(s)


def test_missing_models_are_unavailable(tmp_path):
    pytest.importorskip("transformers")
    with pytest.raises(MetricUnavailable) as err:
        ClipScorer(str(tmp_path / "no_such_model"))
    assert "\n" not in err.value.reason and "no_such_model" in err.value.reason
    with pytest.raises(MetricUnavailable):
        InceptionScorer(str(tmp_path / "no_such_classifier"))


def test_uncached_hub_model_fails_fast_offline(monkeypatch):
    pytest.importorskip("transformers")
    from text2room.models import common

    monkeypatch.setattr(common, "hub_unreachable", lambda: "huggingface.co is unreachable (test)")
    with pytest.raises(MetricUnavailable) as err:
        ClipScorer("text2room-tests/no-such-clip-model")
    assert "unreachable (test)" in err.value.reason


def test_inception_score():
    assert inception_score_from_probs(np.full((10, 4), 0.25)) == pytest.approx(1.0)
    assert inception_score_from_probs(np.eye(4)[np.arange(12) % 4]) == pytest.approx(4.0)


IS_IMAGES = [np.random.default_rng(k).random((32, 32, 3)).astype(np.float32) for k in range(5)]


@pytest.fixture(scope="module")
def tiny_classifiers(tmp_path_factory):
    """Two tiny ViT classifiers with 5 classes (a folder each): "distinct" gives image k of ``IS_IMAGES`` class k
    with probability 1 (to float precision), "uniform" gives every image the uniform distribution."""
    pytest.importorskip("transformers")
    import torch
    from transformers import ViTConfig, ViTForImageClassification, ViTImageProcessor

    torch.manual_seed(0)
    cfg = ViTConfig(image_size=32, patch_size=8, hidden_size=16, intermediate_size=32, num_hidden_layers=1,
                    num_attention_heads=2, num_labels=5)
    model = ViTForImageClassification(cfg).eval()
    processor = ViTImageProcessor(size={"height": 32, "width": 32})
    # the classifier's input feature f_k of each image, through the scorer's preprocessing
    feats = []
    hook = model.classifier.register_forward_hook(lambda mod, args, out: feats.append(args[0].detach().clone()))
    pixels = processor(images=[(im * 255).round().astype(np.uint8) for im in IS_IMAGES], return_tensors="pt")
    with torch.no_grad():
        model(pixel_values=pixels["pixel_values"])
    hook.remove()
    f = feats[0].double()
    unit = f / f.norm(dim=1, keepdim=True)
    # weight rows c·f_j/|f_j|: logit_kj = c·|f_k|·cos(f_k, f_j) is largest at j = k (Cauchy-Schwarz), by a
    # margin c·|f_k|·(1 - cos) that c makes 60 (softmax then one-hot to e^-60)
    cos = unit @ unit.T
    gap = (f.norm(dim=1) * (1 - (cos - 2 * torch.eye(5, dtype=cos.dtype)).max(1).values)).min()
    assert gap > 1e-3  # the five images give five different features
    paths = {}
    for name, weight in (("distinct", 60.0 / gap * unit), ("uniform", torch.zeros_like(unit))):
        with torch.no_grad():
            model.classifier.weight.copy_(weight.float())
            model.classifier.bias.zero_()
        paths[name] = tmp_path_factory.mktemp(name)
        model.save_pretrained(paths[name])
        processor.save_pretrained(paths[name])
    return {k: str(v) for k, v in paths.items()}


def test_inception_scorer_with_tiny_classifier(tiny_classifiers):
    distinct = InceptionScorer(tiny_classifiers["distinct"])
    probs = distinct.class_probabilities(IS_IMAGES)
    np.testing.assert_allclose(probs, np.eye(5), atol=1e-9)
    # one-hot p(y|x) over 5 distinct classes: IS = 5; two images of each of two classes: IS = 2
    assert distinct.score(IS_IMAGES) == pytest.approx(5.0, rel=1e-9)
    assert InceptionScorer(tiny_classifiers["distinct"], batch_size=2).score(IS_IMAGES) == pytest.approx(5.0, rel=1e-9)
    assert distinct.score(IS_IMAGES[:2] * 2) == pytest.approx(2.0, rel=1e-9)
    # p(y|x) = p(y) for every image: IS = 1
    assert InceptionScorer(tiny_classifiers["uniform"]).score(IS_IMAGES) == pytest.approx(1.0, rel=1e-12)


# ---------------------------------------------------------------------------- a run directory


def test_evaluate_run_writes_metrics_and_views(tmp_path, tiny_clip, tiny_classifiers):
    gt = colored_room()
    c = [0.3, 1.4, 0.2]
    pred = scale_mesh_about(gt, c, 1.1)
    pred.to_trimesh().export(tmp_path / "mesh.ply")
    gt.to_trimesh().export(tmp_path / "ground_truth.ply")
    (tmp_path / "run.json").write_text(json.dumps({"prompt": "a bedroom", "first_camera_center": c}))
    m = evaluate_run(tmp_path, n_views=4, n_points=5000, resolution=32, clip_model=tiny_clip,
                     inception_model=tiny_classifiers["uniform"])
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk == m
    g = m["geometry"]
    for key in ["accuracy", "completeness", "chamfer_l1", "precision@0.05", "recall@0.05", "fscore@0.05",
                "scale", "chamfer_l1_scaled", "fscore@0.05_scaled"]:
        assert key in g
    assert g["scale"] == pytest.approx(1 / 1.1, rel=0.01)
    assert m["hole_ratio"] == 0.0 and m["reference_hole_ratio"] == 0.0
    assert m["stretched_face_ratio"] == 1.0  # the box's 12 faces all have edges of metres (> δ_edge = 0.1 m)
    assert set(m["novel_view"]) >= {"psnr", "ssim"}
    assert m["inception_score"] == pytest.approx(1.0, rel=1e-12)  # the uniform classifier
    pngs = sorted((tmp_path / "eval_views").glob("view_*.png"))
    assert [p.name for p in pngs] == [f"view_{i:03d}.png" for i in range(4)]
    # the CLIP score is that of the saved views against run.json's prompt
    from PIL import Image

    views = [np.asarray(Image.open(p).convert("RGB")) for p in pngs]
    assert m["clip_score"] == pytest.approx(ClipScorer(tiny_clip).score(views, "a bedroom"), abs=1e-4)
    assert m["clip_score"] != pytest.approx(ClipScorer(tiny_clip).score(views, "a zebra"), abs=1e-4)
    cams = json.loads((tmp_path / "eval_views" / "cameras.json").read_text())
    assert len(cams["views"]) == 4
    table = format_table(m)
    assert "chamfer_l1" in table and "clip_score" in table


def test_evaluate_run_without_reference_or_models(tmp_path):
    room = colored_room()
    room.to_trimesh().export(tmp_path / "mesh.ply")
    (tmp_path / "run.json").write_text(json.dumps({
        "prompt": "a kitchen", "first_camera_center": [0, 1.5, 0],
        "room": {"floor_y": 0.0, "ceiling_y": 3.0, "footprint": [[-2, -2], [2, -2], [2, 2], [-2, 2]]}}))
    m = evaluate_run(tmp_path, n_views=3, resolution=24, clip_model=str(tmp_path / "missing"))
    assert "skipped" in m["geometry"] and "skipped" in m["novel_view"]
    assert m["hole_ratio"] == 0.0 and m["views"]["positions"] == "room"
    reason = m["clip_score"]["skipped"]  # the missing folder, or (without the models extra) the extra to install
    assert "missing" in reason or "text2room[models]" in reason
    assert "skipped: " in format_table(m)
