"""``body_features: resnet``: a ResNet's layer 3 through transformers, from a tiny random-weight
checkpoint saved in the official (classification) layout and reloaded offline."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reach.io.errors import FileFieldError
from reach.perception import backends

transformers = pytest.importorskip("transformers", reason="the 'transformers' extra is not installed")

TINY = {"embedding_size": 8, "hidden_sizes": [8, 12, 16, 20], "depths": [1, 1, 1, 1], "layer_type": "basic"}


@pytest.fixture(scope="module")
def external(tmp_path_factory):
    """A ``perception.external`` directory holding ``resnet/``: a ResNetForImageClassification
    (the layout of ``microsoft/resnet-50``) with random weights."""
    root = tmp_path_factory.mktemp("external")
    torch.manual_seed(0)
    model = transformers.ResNetForImageClassification(transformers.ResNetConfig(**TINY, num_labels=3)).eval()
    model.save_pretrained(root / "resnet")
    return root


def test_layer3_of_a_saved_resnet_loads_offline_and_matches_the_model_run_by_hand(external, tmp_path):
    spec = backends.BACKENDS["body_features"]["resnet"]
    assert spec.missing(tmp_path, external) == []  # needs no pretrained REACH weights
    feats = backends.load_backend("body_features", "resnet", tmp_path, external=external, crop_hw=(64, 48))
    assert isinstance(feats, backends.BodyFeatureBackend)
    assert feats.crop_hw == (64, 48) and feats.channels == TINY["hidden_sizes"][2]
    rng = np.random.default_rng(1)
    crops = rng.integers(0, 256, (2, 64, 48, 3), dtype=np.uint8)
    out = feats(crops)
    assert out.shape == (2, 16, 4, 3) and out.dtype == torch.float32 and torch.isfinite(out).all()
    torch.testing.assert_close(feats(crops), out, rtol=0, atol=0)  # deterministic
    # the independent route: the whole classification model's stage-3 hidden state on a crop
    # normalised here by hand (RGB in [0, 1], ImageNet mean/std)
    rgb = crops[..., ::-1].astype(np.float64) / 255.0
    x = (rgb - [0.485, 0.456, 0.406]) / [0.229, 0.224, 0.225]
    full = transformers.ResNetModel.from_pretrained(external / "resnet", local_files_only=True).eval()
    with torch.no_grad():
        hidden = full(torch.as_tensor(x.transpose(0, 3, 1, 2), dtype=torch.float32), output_hidden_states=True)
    torch.testing.assert_close(out, hidden.hidden_states[3], rtol=1e-5, atol=1e-5)


def test_a_resnet_backend_refuses_what_is_not_a_resnet(external, tmp_path):
    with pytest.raises(backends.BackendUnavailable) as err:
        backends.load_backend("body_features", "resnet", tmp_path, external=tmp_path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("body_features backend 'resnet':")
    assert str(tmp_path / "resnet" / "config.json") in msg
    bad = tmp_path / "bad"
    transformers.ViTModel(
        transformers.ViTConfig(hidden_size=8, num_hidden_layers=1, num_attention_heads=2)
    ).save_pretrained(bad / "resnet")
    with pytest.raises(FileFieldError, match=r"config\.json.*model_type 'vit': expected a ResNet"):
        backends.load_backend("body_features", "resnet", tmp_path, external=bad)
    with pytest.raises(ValueError, match="multiples of 16"):
        backends.load_backend("body_features", "resnet", tmp_path, external=external, crop_hw=(60, 48))
