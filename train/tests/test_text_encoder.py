"""export-text-encoder: the folder of DESIGN §4.7, agreeing with sentence-transformers."""

import json

import numpy as np
import onnxruntime as ort
import pytest

from sadp_train.text_encoder import REFERENCE_TEXTS, _tokenize, export_text_encoder


@pytest.fixture(scope="module")
def encoder_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("text-encoder")
    export_text_encoder(out)
    return out


def test_folder_layout_and_metadata(encoder_dir):
    for name in ("model.onnx", "tokenizer.json", "encoder.json", "reference.json"):
        assert (encoder_dir / name).is_file(), name
    enc = json.loads((encoder_dir / "encoder.json").read_text())
    assert enc["id"] == "all-MiniLM-L6-v2" and enc["dim"] == 384
    assert enc["pooling"] == "mean" and enc["normalise"] is True and enc["max_length"] == 128
    ref = json.loads((encoder_dir / "reference.json").read_text())
    assert ref["texts"] == REFERENCE_TEXTS
    emb = np.array(ref["embeddings"])
    assert emb.shape == (len(REFERENCE_TEXTS), 384)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    # The tokenizer pads to 128; the reference ids show it (mask marks the real tokens).
    assert len(ref["tokens"]["input_ids"]) == 128
    assert 2 < sum(ref["tokens"]["attention_mask"]) < 128


def test_onnx_matches_sentence_transformers(encoder_dir):
    from sentence_transformers import SentenceTransformer

    from sadp_train.text_encoder import minilm_dir

    st = SentenceTransformer(str(minilm_dir()), device="cpu")
    want = st.encode(REFERENCE_TEXTS, normalize_embeddings=True)
    ids, mask = _tokenize(encoder_dir / "tokenizer.json", REFERENCE_TEXTS)
    sess = ort.InferenceSession(str(encoder_dir / "model.onnx"), providers=["CPUExecutionProvider"])
    got = sess.run(["embedding"], {"input_ids": ids, "attention_mask": mask})[0]
    assert got.shape == (len(REFERENCE_TEXTS), 384)
    cos = (got * want).sum(-1)
    assert cos.min() > 0.9999
    # Different texts give clearly different embeddings (the pooling uses the real mask).
    assert (got[0] * got[5]).sum() < 0.9
