"""RadarSegDataModule: splits (splits.yaml, overrides, Hydra), prepare_data and its errors,
setup per stage, standardisation on the training split, class frequencies, loaders."""

from __future__ import annotations

import sys
import types
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
import yaml
from h5_fixtures import write_dataset, write_sequence
from omegaconf import OmegaConf

from ross.config import CONF_DIR, HYDRA_VERSION_BASE
from ross.datasets.datamodule import RadarSegDataModule
from ross.errors import RossConfigError, RossDataError
from ross.taxonomy import BUSHES, GROUND, OBSTACLES

CLASSES = {"name": "cls3", "names": ["ground", "bushes", "obstacles"],
           "groups": {"ground": list(GROUND), "bushes": list(BUSHES), "obstacles": list(OBSTACLES)}}
CH1 = {"name": "ch1", "frames": 1, "normalization": {"kind": "log"}, "first_frames": "replicate"}


def make_dm(root: Path, **kw) -> RadarSegDataModule:
    kw.setdefault("input", CH1)
    kw.setdefault("classes", CLASSES)
    kw.setdefault("batch_size", 2)
    return RadarSegDataModule(root=root, **kw)


@pytest.fixture()
def root(tmp_path: Path) -> Path:
    return write_dataset(tmp_path / "h5", ["a", "b", "c", "d"], splits={"train": ["a", "b"], "val": ["c"]}, n=4)


# ----------------------------------------------------------------------------- splits


def test_splits_from_splits_yaml_and_test_falls_back_to_val(root: Path) -> None:
    dm = make_dm(root, augment={"rotate_deg": 90})
    assert dm.splits() == {"train": ["a", "b"], "val": ["c"]}
    dm.prepare_data()
    dm.setup("fit")
    assert len(dm.datasets["train"]) == 8 and len(dm.datasets["val"]) == 4
    assert dm.datasets["train"].augment is not None and dm.datasets["val"].augment is None
    dm.setup("test")
    assert [i.sequence for i in dm.datasets["test"].infos] == ["c"]
    assert dm.num_classes == 3 and dm.class_names == ["ground", "bushes", "obstacles"] and dm.in_channels == 1


def test_split_entries_given_override_splits_yaml(root: Path) -> None:
    dm = make_dm(root, splits={"train": ["d"], "val": None, "test": ["a", "b"]})
    assert dm.splits() == {"train": ["d"], "val": ["c"], "test": ["a", "b"]}
    dm.setup(None)
    assert {k: [i.sequence for i in ds.infos] for k, ds in dm.datasets.items()} == {
        "train": ["d"], "val": ["c"], "test": ["a", "b"]}


def test_splits_without_splits_yaml(tmp_path: Path) -> None:
    root = write_dataset(tmp_path, ["x", "y"], n=2)
    (root / "splits.yaml").unlink()
    with pytest.raises(RossDataError, match="no splits"):
        make_dm(root).prepare_data()
    dm = make_dm(root, splits={"train": ["x"], "val": ["y"], "test": None})
    dm.prepare_data()
    with pytest.raises(RossConfigError, match="split 'train' has no sequences"):
        make_dm(root, splits={"val": ["y"]}).setup("fit")


def test_bad_splits_values_are_errors(root: Path) -> None:
    with pytest.raises(RossConfigError, match="unknown splits"):
        make_dm(root, splits={"training": ["a"]})
    (root / "splits.yaml").write_text("train: a\n")
    with pytest.raises(RossDataError, match="splits.yaml.*list of sequence names"):
        make_dm(root).splits()


def _compose(tmp_path: Path, overrides: list[str]):
    """Compose conf/data/h5.yaml and conf/input/ch3.yaml through Hydra with CLI overrides."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    primary = tmp_path / "conf"
    primary.mkdir(exist_ok=True)
    (primary / "primary.yaml").write_text(yaml.safe_dump({
        "defaults": [{"data": "h5"}, {"input": "ch3"}, "_self_"],
        "hydra": {"searchpath": [f"file://{CONF_DIR}"]},
        "classes": {**CLASSES, "num_classes": "${len:${classes.names}}"},
        "seed": 7,
    }))
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(primary), **HYDRA_VERSION_BASE):
        return compose(config_name="primary", overrides=overrides)


def test_hydra_overrides_of_the_data_group(tmp_path: Path, root: Path) -> None:
    from hydra.utils import instantiate

    cfg = _compose(tmp_path, [f"data.root={root}", "data.splits.train=[a,d]", "data.splits.val=[b]"])
    assert cfg.input.in_channels == 3
    dm = instantiate(cfg.data)
    assert isinstance(dm, RadarSegDataModule)
    assert dm.splits() == {"train": ["a", "d"], "val": ["b"]}  # no test -> falls back to val
    assert dm.seed == 7 and dm.frames == 3 and dm.num_classes == cfg.classes.num_classes == 3
    dm.prepare_data()
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    b = cfg.data.batch_size
    assert batch["image"].shape == (b, 3, 64, 64) and batch["mask"].shape == (b, 64, 64)

    plain = instantiate(_compose(tmp_path, [f"data.root={root}"]).data)  # nulls -> splits.yaml
    assert plain.splits() == {"train": ["a", "b"], "val": ["c"]}


def test_data_root_must_be_set() -> None:
    with pytest.raises(RossConfigError, match="data.root"):
        make_dm("???")


# ----------------------------------------------------------------------------- prepare_data


def test_missing_root_and_missing_sequence_are_data_errors(tmp_path: Path, root: Path) -> None:
    with pytest.raises(RossDataError, match=r"nowhere: data root not found.*ross sim.*ross labels"):
        make_dm(tmp_path / "nowhere").prepare_data()
    (root / "b.h5").unlink()
    with pytest.raises(RossDataError, match=r"b\.h5: sequence file of split 'train' not found.*ross labels"):
        make_dm(root).prepare_data()
    with pytest.raises(RossDataError, match=r"b\.h5"):
        make_dm(root).setup("fit")


def test_generate_without_label_generation_is_a_config_error(root: Path, monkeypatch) -> None:
    for name in ("ross.datasets.labelgen", "ross.datasets.labelgen.prepare"):  # no ensure_dataset anywhere
        monkeypatch.setitem(sys.modules, name, types.ModuleType(name))
    with pytest.raises(RossConfigError, match="label generation is unavailable"):
        make_dm(root, generate={"source": "twin"}).prepare_data()


def test_generate_calls_ensure_dataset_then_checks_files(tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "made"
    calls: list[dict] = []

    def ensure_dataset(cfg):
        calls.append(cfg)
        write_dataset(out, ["s0", "s1"], n=2)
        return out

    module = types.ModuleType("ross.datasets.labelgen")
    module.ensure_dataset = ensure_dataset  # the contract's name, on the package
    monkeypatch.setitem(sys.modules, "ross.datasets.labelgen", module)
    dm = make_dm(out, generate=OmegaConf.create({"source": "twin", "seed": 3}))
    dm.prepare_data()
    assert calls == [{"source": "twin", "seed": 3}]
    dm.setup("fit")
    assert len(dm.datasets["train"]) == 2
    with pytest.raises(RossConfigError, match="data.root"):
        make_dm(tmp_path / "elsewhere", generate={"source": "twin"}).prepare_data()


# ----------------------------------------------------------------------------- statistics


def test_standardize_uses_training_split_statistics_only(tmp_path: Path) -> None:
    root = tmp_path / "h5"
    rng = np.random.default_rng(0)
    write_sequence(root, "tr", n=3, radar=rng.integers(1000, 3000, (3, 64, 64), dtype=np.uint16))
    write_sequence(root, "va", n=3, radar=rng.integers(40000, 60000, (3, 64, 64), dtype=np.uint16))
    dm = make_dm(root, splits={"train": ["tr"], "val": ["va"]},
                 input={"frames": 1, "normalization": {"kind": "standardize", "base": "linear"}})
    dm.setup("validate")  # val alone still standardises with the training statistics
    with h5py.File(root / "tr.h5", "r") as f:
        train = f["radar"][...] / 65535.0
    assert dm.normalization_stats["mean"] == pytest.approx(train.mean(), rel=1e-9)
    assert dm.normalization_stats["std"] == pytest.approx(train.std(), rel=1e-9)
    with h5py.File(root / "va.h5", "r") as f:
        val0 = f["radar"][0] / 65535.0
    got = dm.datasets["val"][0]["image"][0].numpy()
    assert got == pytest.approx((val0 - train.mean()) / train.std(), abs=1e-4)
    assert got.mean() > 10  # val is far brighter than train: not its own statistics

    given = make_dm(root, splits={"train": ["tr"], "val": ["va"]},
                    input={"frames": 1, "normalization": {"kind": "standardize", "base": "linear",
                                                          "mean": 0.5, "std": 0.1}})
    given.setup("validate")
    assert given.normalization_stats == {"mean": 0.5, "std": 0.1}


def test_class_frequencies_of_the_training_split(root: Path) -> None:
    dm = make_dm(root)
    freq = dm.class_frequencies()
    counts = np.zeros(3)
    for name in ("a", "b"):
        with h5py.File(root / f"{name}.h5", "r") as f:
            ids = dm.remap[f["label"][...]][f["valid"][...]]
        counts += [np.count_nonzero(ids == k) for k in range(3)]
    assert freq == pytest.approx(counts / counts.sum())
    assert freq.sum() == pytest.approx(1.0)


# ----------------------------------------------------------------------------- loaders


def test_dataloaders_per_split_and_seeded_shuffle(root: Path) -> None:
    dm = make_dm(root, batch_size=3, seed=5)
    dm.setup("fit")
    train = dm.train_dataloader()
    assert train.drop_last and len(train) == 2  # 8 scans, batches of 3
    order1 = [b["index"].tolist() + [s for s in b["sequence"]] for b in train]
    order2 = [b["index"].tolist() + [s for s in b["sequence"]] for b in dm.train_dataloader()]
    assert order1 == order2
    val = dm.val_dataloader()
    assert not val.drop_last and sum(len(b["index"]) for b in val) == 4
    assert [b["sequence"][0] for b in dm.dataloader("test")] == ["c", "c"]


def test_workers_are_persistent(root: Path) -> None:
    dm = make_dm(root, num_workers=1)
    dm.setup("validate")
    loader = dm.val_dataloader()
    assert loader.persistent_workers
    batches = [b["image"] for b in loader]
    assert torch.cat(batches).shape == (4, 1, 64, 64)


# ----------------------------------------------------------------------------- mask targets


def twin_root(tmp_path: Path, with_age: bool = True) -> Path:
    """Sequences a, b (train) and c (val) whose /truth differs from /label: the labels are all grass
    (ground), the truth bush (bushes) with a void band, and /age (when ``with_age``) 0 s left, 9 s right."""
    root = tmp_path / "twin"
    for seed, name in enumerate("abc"):
        labels = np.full((2, 64, 64), 3, dtype=np.uint8)
        truth = np.full((2, 64, 64), 19, dtype=np.uint8)
        truth[:, :, :8] = 0
        valid = np.random.default_rng(seed).random((2, 64, 64)) < 0.9
        age = np.where(np.arange(64) < 32, 0.0, 9.0)[None, None, :].repeat(64, 1).repeat(2, 0)
        age[~valid] = np.nan
        write_sequence(root, name, n=2, seed=seed, labels=labels, valid=valid, truth=truth,
                       age=age if with_age else None)
    (root / "splits.yaml").write_text(yaml.safe_dump({"train": ["a", "b"], "val": ["c"]}))
    return root


def test_eval_target_reaches_the_val_and_test_splits_but_not_the_train_one(tmp_path: Path) -> None:
    root = twin_root(tmp_path)
    dm = make_dm(root, eval_target="truth")
    dm.setup(None)
    assert {k: ds.target for k, ds in dm.datasets.items()} == {"train": "label", "val": "truth", "test": "truth"}
    train = next(iter(dm.dataloader("train", shuffle=False)))["mask"]
    val = next(iter(dm.val_dataloader()))["mask"]
    assert set(torch.unique(train).tolist()) == {0, 255}  # grass -> ground, 255 where not valid
    assert (val[:, :, :8] == 255).all() and (val[:, :, 8:] == 1).all()  # the truth: void ignored, bush
    everywhere = make_dm(root, target="truth")
    everywhere.setup("fit")
    assert everywhere.datasets["train"].target == everywhere.datasets["val"].target == "truth"


def test_targets_and_age_leave_class_weights_and_the_inference_record_alone(tmp_path: Path) -> None:
    root = twin_root(tmp_path)
    plain = make_dm(root)
    for other in (make_dm(root, eval_target="truth"), make_dm(root, target="truth"), make_dm(root, max_age_s=1.0)):
        assert other.class_frequencies() == pytest.approx(plain.class_frequencies())  # the training /label
        assert other.inference_config() == plain.inference_config()
    assert plain.class_frequencies() == pytest.approx([1.0, 0.0, 0.0])  # all grass: not the truth's bushes


def test_max_age_reaches_every_split_and_needs_the_age_channel(tmp_path: Path) -> None:
    dm = make_dm(twin_root(tmp_path), max_age_s=1.0, eval_target="truth")
    dm.setup("fit")
    assert dm.datasets["train"].max_age_s == 1.0 and dm.datasets["val"].max_age_s is None  # truth has no age
    mask = next(iter(dm.dataloader("train", shuffle=False)))["mask"]
    assert (mask[:, :, 32:] == 255).all() and (mask[:, :, :32] == 0).any()  # the 9 s old half is ignored
    old = make_dm(twin_root(tmp_path / "old", with_age=False), max_age_s=1.0)
    with pytest.raises(RossDataError, match=r"a\.h5: no /age dataset.*regenerate its labels with the age channel"):
        old.setup("fit")


@pytest.mark.parametrize("kw, key", [({"target": "lidar"}, "data.target"), ({"eval_target": "gt"}, "data.eval_target"),
                                     ({"max_age_s": -1}, "data.max_age_s")])
def test_bad_target_and_age_settings_are_config_errors(root: Path, kw: dict, key: str) -> None:
    with pytest.raises(RossConfigError, match=key):
        make_dm(root, **kw)


def test_hydra_keys_of_the_mask_targets(tmp_path: Path, root: Path) -> None:
    from hydra.utils import instantiate

    default = instantiate(_compose(tmp_path, [f"data.root={root}"]).data)
    assert (default.target, default.eval_target, default.max_age_s) == ("label", None, None)
    given = instantiate(_compose(tmp_path, [f"data.root={root}", "data.eval_target=truth", "data.max_age_s=1.5"]).data)
    assert (given.target, given.eval_target, given.max_age_s) == ("label", "truth", 1.5)
