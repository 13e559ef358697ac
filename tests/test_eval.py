"""eval.py on a saved checkpoint: results.json content, and the checkpoint-classes check."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from ross.commands.classes import load_classes
from ross.errors import RossConfigError
from ross.evaluate import evaluate
from ross.taxonomy import IGNORE_INDEX, build_remap
from ross.train import train
from train_fixtures import compose_run, make_data, run_script, tiny_overrides

EVAL_OVERRIDES = ["data=h5", "model=deeplabv3_compact", "model.width=8", "trainer=cpu", "trainer.enable_progress_bar=false"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(data root, training run folder, its best checkpoint) of a 2-step ch1cls3 run."""
    tmp = tmp_path_factory.mktemp("eval")
    data = make_data(tmp / "h5")
    run = tmp / "train_run"
    _, objects = train(compose_run("train", run, tiny_overrides(data)))
    return data, run, Path(objects["checkpoint"])


def labelled_pixels(data_root: Path, sequence: str, classes: str) -> int:
    """Pixels of ``sequence`` that are valid and map to a training class (counted from the file)."""
    cfg = load_classes(classes)
    remap = build_remap(cfg["names"], cfg["groups"])
    with h5py.File(data_root / f"{sequence}.h5") as f:
        label, valid = f["label"][:], f["valid"][:]
    return int(((remap[label] != IGNORE_INDEX) & valid).sum())


def test_eval_writes_results(trained: tuple[Path, Path, Path], tmp_path: Path) -> None:
    data, run, ckpt = trained
    cfg = compose_run("eval", tmp_path, [f"data.root={data}", f"ckpt_path={ckpt}", "split=val", *EVAL_OVERRIDES])
    metrics, _ = evaluate(cfg)
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["experiment"] == "ch1cls3" and doc["split"] == "val" and doc["checkpoint"] == str(ckpt)
    assert doc["classes"] == ["ground", "bushes", "obstacles"]
    cm = np.array(doc["confusion_matrix"])
    assert cm.sum() == labelled_pixels(data, "seq02", "cls3")  # every labelled val pixel, once
    diag, rows, cols = np.diag(cm), cm.sum(1), cm.sum(0)
    for i, name in enumerate(doc["classes"]):
        assert doc["iou"][name] == pytest.approx(diag[i] / (rows[i] + cols[i] - diag[i]))
        assert doc["acc"][name] == pytest.approx(diag[i] / rows[i])
    assert doc["aacc"] == pytest.approx(diag.sum() / cm.sum())
    assert doc["miou"] == pytest.approx(metrics["val/mIoU"], abs=1e-6)
    assert doc["config"]["ckpt_path"] == str(ckpt)
    assert (tmp_path / "confusion.png").is_file()
    # the same checkpoint on the same split gives what training wrote after validating it
    train_doc = json.loads((run / "results.json").read_text())
    assert train_doc["checkpoint"] == str(ckpt) and train_doc["confusion_matrix"] == doc["confusion_matrix"]


def test_eval_with_the_device_transform_equals_the_cpu_path(trained: tuple[Path, Path, Path], tmp_path: Path) -> None:
    """eval.py runs the split through the data module (its on_after_batch_transfer finishes raw batches);
    without augmentation a ch1 batch is not resampled, so both modes give the same matrix."""
    data, _, ckpt = trained
    docs, split = [], "val"
    for mode in ("cpu", "device"):
        cfg = compose_run("eval", tmp_path / mode, [f"data.root={data}", f"ckpt_path={ckpt}", f"split={split}",
                                                    f"data.transform_on={mode}", *EVAL_OVERRIDES])
        _, objects = evaluate(cfg)
        assert objects["datamodule"].datasets[split].transform_on == mode
        docs.append(json.loads((tmp_path / mode / "results.json").read_text()))
    assert docs[0]["split"] == docs[1]["split"] == split
    assert docs[0]["confusion_matrix"] == docs[1]["confusion_matrix"]
    assert np.sum(docs[0]["confusion_matrix"]) == labelled_pixels(data, "seq02", "cls3")


def test_eval_target_truth_scores_against_the_truth(trained: tuple[Path, Path, Path], tmp_path: Path) -> None:
    """``data.eval_target=truth``: the confusion matrix counts the truth's pixels (bush, void ignored),
    not the generated labels'."""
    data, _, ckpt = trained
    twin = tmp_path / "twin"
    shutil.copytree(data, twin)
    with h5py.File(twin / "seq02.h5", "a") as f:
        truth = np.full(f["label"].shape, 19, dtype=np.uint8)  # bush everywhere ...
        truth[:, :, :10] = 0  # ... but a void band
        f.create_dataset("truth", data=truth, chunks=(1, *truth.shape[1:]))
    cfg = compose_run("eval", tmp_path / "run", [f"data.root={twin}", f"ckpt_path={ckpt}", "split=val",
                                                 "data.eval_target=truth", *EVAL_OVERRIDES])
    evaluate(cfg)
    cm = np.array(json.loads((tmp_path / "run" / "results.json").read_text())["confusion_matrix"])
    assert cm.sum() == np.count_nonzero(truth) != labelled_pixels(data, "seq02", "cls3")
    assert cm[1].sum() == cm.sum()  # every pixel's true class is bushes


def test_checkpoint_with_other_classes_is_refused(trained: tuple[Path, Path, Path], tmp_path: Path) -> None:
    data, _, ckpt = trained
    cfg = compose_run("eval", tmp_path, [f"data.root={data}", f"ckpt_path={ckpt}", "experiment=ch1cls2_1",
                                         *EVAL_OVERRIDES])
    with pytest.raises(RossConfigError) as e:
        evaluate(cfg)
    msg = str(e.value)
    assert str(ckpt) in msg and "['ground', 'bushes', 'obstacles']" in msg and "['ground', 'obstacles+bushes']" in msg
    assert not (tmp_path / "results.json").exists()


def test_eval_script(trained: tuple[Path, Path, Path], tmp_path: Path) -> None:
    data, _, ckpt = trained
    common = [f"data.root={data}", f"ckpt_path={ckpt}", *EVAL_OVERRIDES]
    res = run_script("eval.py", [*common, "split=val", f"hydra.run.dir={tmp_path / 'ok'}"])
    assert res.returncode == 0, res.stderr[-3000:]
    assert json.loads((tmp_path / "ok" / "results.json").read_text())["split"] == "val"
    res = run_script("eval.py", [*common, "classes=cls2_2", f"hydra.run.dir={tmp_path / 'bad'}"])
    assert res.returncode == 2
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("eval.py: error:")]
    assert len(errors) == 1 and "trained for classes" in errors[0] and "Traceback" not in res.stderr
    res = run_script("eval.py", [f"data.root={data}", f"ckpt_path={tmp_path / 'none.ckpt'}", *EVAL_OVERRIDES,
                                 f"hydra.run.dir={tmp_path / 'missing'}"])
    assert res.returncode == 2 and "none.ckpt not found" in res.stderr
