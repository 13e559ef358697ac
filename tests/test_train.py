"""Training on 64x64 fixture data: each of the six configurations, repeatability, resume, debug, errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from ross.errors import RossConfigError
from ross.train import train
from train_fixtures import TINY_MODEL, compose_run, make_data, run_script, tiny_overrides

# (experiment, extra overrides exercising the other options on the way; EFFECTS checks each one)
SIX = [
    ("ch1cls3", []),
    ("ch3cls3", ["task.class_weights=true", "model=deeplabv3", "model.backbone=mobilenet_v3_large",
                 "model.aux_loss=true", "task.train_metrics=true"]),
    ("ch1cls2_1", ["model=lraspp"]),
    ("ch3cls2_1", ["logger=many_loggers"]),
    ("ch1cls2_2", ["optimizer=sgd", "scheduler=poly"]),
    ("ch3cls2_2", ["scheduler=none"]),
]


def _trained(task, ckpt: dict, prefix: str) -> list[bool]:
    """Per parameter named ``prefix*``: did the optimiser see a gradient (a non-zero first moment)?
    The optimiser's state is indexed as the task passed its parameters (``configure_optimizers``)."""
    names = [n for n, p in task.named_parameters() if p.requires_grad]
    state = ckpt["optimizer_states"][0]["state"]
    return [any(v.abs().sum() > 0 for k, v in state.get(i, {}).items() if k in ("exp_avg", "momentum_buffer"))
            for i, n in enumerate(names) if n.startswith(prefix)]


def _effects(extra: list[str], cfg, objects, ckpt: dict) -> None:
    """The effect of each option of ``extra`` (and of the defaults: AdamW with cosine warm-up)."""
    group = ckpt["optimizer_states"][0]["param_groups"][0]
    base = float(cfg.optimizer.lr)
    net = objects["task"].net
    if "model.aux_loss=true" in extra:  # an auxiliary head, and the optimiser trained it
        trained = _trained(objects["task"], ckpt, "net.aux_classifier.")
        assert net.aux_classifier is not None and trained and all(trained)
    else:
        assert getattr(net, "aux_classifier", None) is None
        assert not any(k.startswith("net.aux_classifier") for k in ckpt["state_dict"])
    if "model=lraspp" in extra:  # the LR-ASPP head fuses the low-level features
        assert type(net.classifier).__name__ == "LRASPPHead" and net.head_takes_dict
        assert "net.classifier.low_classifier.weight" in ckpt["state_dict"]
    if "optimizer=sgd" in extra:  # SGD with momentum, poly decay: (1 - 2/2)^0.9 = 0 after the 2 of 2 steps
        assert "momentum" in group and group["momentum"] == 0.9 and "betas" not in group
        assert group["lr"] == 0.0
    else:  # AdamW
        assert "betas" in group and group["weight_decay"] == pytest.approx(1e-4)
    if "scheduler=none" in extra:  # a constant learning rate, no scheduler saved
        assert group["lr"] == base and ckpt["lr_schedulers"] == []
    elif "optimizer=sgd" not in extra:  # cosine's linear warm-up: (2 + 1) / 50 of lr after 2 steps
        assert group["lr"] == pytest.approx(base * 3 / 50) and len(ckpt["lr_schedulers"]) == 1


@pytest.fixture(scope="module")
def data_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_data(tmp_path_factory.mktemp("h5"))


def _run(data_root: Path, out: Path, overrides: list[str], steps: int = 2, log_dir: Path | None = None):
    """A tiny run; an override choosing ``model=...`` replaces the tiny default model."""
    model = [o for o in overrides if o.startswith("model")] or TINY_MODEL
    rest = [o for o in overrides if not o.startswith("model")]
    cfg = compose_run("train", out, tiny_overrides(data_root, steps, model) + rest, log_dir=log_dir)
    return cfg, *train(cfg)


@pytest.mark.parametrize("experiment,extra", SIX, ids=[e for e, _ in SIX])
def test_six_configurations_train(data_root: Path, tmp_path: Path, experiment: str, extra: list[str]) -> None:
    cfg, metrics, objects = _run(data_root, tmp_path / "run", [f"experiment={experiment}", *extra])
    assert objects["trainer"].global_step == 2
    doc = json.loads((tmp_path / "run" / "results.json").read_text())
    names = list(cfg.classes.names)
    assert doc["experiment"] == experiment and doc["classes"] == names and doc["split"] == "val"
    assert set(doc["iou"]) == set(doc["acc"]) == set(names)
    cm = np.array(doc["confusion_matrix"])
    assert cm.shape == (len(names), len(names)) and cm.sum() > 0
    assert doc["miou"] == pytest.approx(metrics["val/mIoU"], abs=1e-6)
    assert Path(doc["checkpoint"]).is_file() and Path(doc["checkpoint"]).parent.name == "checkpoints"
    assert doc["config"]["name"] == experiment and doc["config"]["input"]["frames"] == cfg.input.frames
    assert (tmp_path / "run" / "confusion.png").is_file()
    assert (tmp_path / "run" / "checkpoints" / "last.ckpt").is_file()
    ckpt = torch.load(doc["checkpoint"], map_location="cpu", weights_only=True)
    assert ckpt["hyper_parameters"]["class_names"] == names
    # the checkpoint rebuilds its own network (ross export, inference): the run's model, its weights
    from ross.models.export import rebuild_net

    net, config = rebuild_net(doc["checkpoint"])
    assert config == dict(doc["config"]["model"], checkpoint=None)
    x = torch.randn(1, cfg.input.in_channels, 32, 32)
    with torch.no_grad():
        torch.testing.assert_close(net(x), objects["task"].net.eval()(x))
    _effects(extra, cfg, objects, ckpt)
    assert ("train/mIoU" in metrics) == ("task.train_metrics=true" in extra)
    if "logger=many_loggers" in extra:
        assert list((tmp_path / "run" / "tensorboard").rglob("events.out.tfevents.*"))
    if "task.class_weights=true" in extra:
        weights = ckpt["hyper_parameters"]["class_weights"]
        assert isinstance(weights, list) and len(weights) == len(names) and all(w > 0 for w in weights)


def test_seed_makes_a_cpu_run_repeatable(data_root: Path, tmp_path: Path) -> None:
    _, m1, _ = _run(data_root, tmp_path / "a", ["seed=7"])
    _, m2, _ = _run(data_root, tmp_path / "b", ["seed=7"])
    keys = [k for k in m1 if k.startswith("val/")]
    assert keys and {k: m1[k] for k in keys} == {k: m2[k] for k in keys}
    _, m3, _ = _run(data_root, tmp_path / "c", ["seed=8"])
    assert m3["val/loss"] != m1["val/loss"]


def test_compile_option_compiles_in_place_and_keeps_checkpoint_keys(data_root: Path, tmp_path: Path) -> None:
    """``compile={backend: eager}`` (no C compiler needed): the run trains through the compiled
    module and its checkpoint has the plain network's keys (``_orig_mod.`` would break export,
    eval and resume)."""
    def net_keys(objects: dict) -> list[str]:
        ckpt = torch.load(objects["checkpoint"], map_location="cpu", weights_only=True)
        return sorted(k for k in ckpt["state_dict"] if k.startswith("net."))

    _, _, compiled = _run(data_root, tmp_path / "c", ["compile={backend: eager}"])
    assert getattr(compiled["task"].net, "_compiled_call_impl", None) is not None
    _, _, plain = _run(data_root, tmp_path / "p", [])
    assert getattr(plain["task"].net, "_compiled_call_impl", None) is None
    assert net_keys(compiled) and net_keys(compiled) == net_keys(plain)


def _logged_steps(run: Path) -> list[int]:
    with open(run / "csv" / "metrics.csv") as f:
        return [int(r["step"]) for r in csv.DictReader(f) if r.get("train/loss_step")]


def test_resume_from_last_checkpoint(data_root: Path, tmp_path: Path) -> None:
    runs = tmp_path / "train" / "runs"  # <log_dir>/<task_name>/runs/<time>_<name>
    _run(data_root, runs / "t1_ch1cls3", [], steps=2, log_dir=tmp_path)
    last = runs / "t1_ch1cls3" / "checkpoints" / "last.ckpt"
    assert torch.load(last, map_location="cpu", weights_only=True)["global_step"] == 2
    _, _, objects = _run(data_root, runs / "t2_ch1cls3", ["ckpt_path=last", "trainer.max_steps=4"], log_dir=tmp_path)
    assert objects["trainer"].global_step == 4
    steps = _logged_steps(runs / "t2_ch1cls3")
    assert steps and min(steps) >= 2  # the resumed run trained steps 3 and 4 only
    second_last = runs / "t2_ch1cls3" / "checkpoints" / "last.ckpt"
    assert torch.load(second_last, map_location="cpu", weights_only=True)["global_step"] == 4
    assert (runs / "t1_ch1cls3" / "results.json").is_file()  # the first run's folder is left alone
    # an explicit path works too; a missing one, or "last" without an earlier run of the name, is an error
    _, _, objects = _run(data_root, tmp_path / "t3", [f"ckpt_path={second_last}", "trainer.max_steps=5"])
    assert objects["trainer"].global_step == 5
    # train=false validates the given checkpoint only
    _, _, objects = _run(data_root, tmp_path / "t4", ["train=false", f"ckpt_path={second_last}"])
    assert objects["checkpoint"] == str(second_last) and objects["trainer"].global_step == 0
    assert json.loads((tmp_path / "t4" / "results.json").read_text())["checkpoint"] == str(second_last)
    with pytest.raises(RossConfigError, match="nope.ckpt: checkpoint file not found"):
        _run(data_root, tmp_path / "x", [f"ckpt_path={tmp_path / 'nope.ckpt'}"])
    with pytest.raises(RossConfigError, match="no earlier run of 'ch3cls3'"):
        _run(data_root, tmp_path / "y", ["ckpt_path=last", "experiment=ch3cls3"], log_dir=tmp_path)


@pytest.mark.parametrize("debug", ["fast_dev_run", "overfit"])
def test_debug_configs_run(data_root: Path, tmp_path: Path, debug: str) -> None:
    extra = ["trainer.max_epochs=2"] if debug == "overfit" else []
    cfg = compose_run("train", tmp_path / "run", tiny_overrides(data_root) + [f"debug={debug}", *extra])
    cfg.trainer.max_steps = -1  # the debug config decides the length
    cfg.trainer.val_check_interval = 1.0
    metrics, objects = train(cfg)
    assert "val/mIoU" in metrics
    if debug == "fast_dev_run":
        assert objects["trainer"].global_step == 1
    else:
        assert objects["trainer"].global_step == 2  # one batch per epoch, two epochs
    assert (tmp_path / "run" / "results.json").is_file()


def test_train_script_reports_a_user_error_in_one_line(tmp_path: Path) -> None:
    res = run_script("train.py", ["data=h5", f"data.root={tmp_path / 'missing'}", f"paths.log_dir={tmp_path}",
                                  "model.width=8", "trainer=cpu"])
    assert res.returncode == 2, res.stderr[-2000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("train.py: error:")]
    assert len(lines) == 1 and "missing: data root not found" in lines[0]
    assert "Traceback" not in res.stderr


def test_the_task_learns_a_learnable_problem(tmp_path: Path) -> None:
    """Training must really fit: radar power determines the class (bright blobs = trees, mid =
    bushes, dark = grass); overfitting one batch drives the loss far below chance (ln 3 ≈ 1.1).

    (Only the training loss is checked: BatchNorm running statistics lag after a few dozen
    steps, so eval-mode predictions of so short a run say nothing about the task.)
    """
    from h5_fixtures import write_sequence

    rng = np.random.default_rng(0)
    size, n = 64, 2
    labels = np.full((n, size, size), 3, np.uint8)  # grass
    for k in range(n):
        for cls in (4, 19, 4, 19):  # tree, bush
            r, c = rng.integers(8, size - 8, 2)
            labels[k, r - 6:r + 6, c - 6:c + 6] = cls
    power = {3: 12000, 19: 26000, 4: 45000}
    radar = np.vectorize(power.get)(labels).astype(np.uint16)
    root = tmp_path / "data"
    for name in ("seq00", "seq01"):
        write_sequence(root / f"{name}.h5", name, n=n, size_px=size, radar=radar, labels=labels,
                       valid=np.ones_like(labels, bool))
    (root / "splits.yaml").write_text("train: [seq00]\nval: [seq01]\n")
    overrides = tiny_overrides(root) + ["debug=overfit", "optimizer=adamw", "optimizer.lr=0.01",
                                        "scheduler=none", "trainer.max_epochs=20", "validate=false",
                                        "+trainer.limit_val_batches=0"]
    cfg = compose_run("train", tmp_path / "run", overrides)
    cfg.trainer.max_steps = -1
    cfg.trainer.val_check_interval = 1.0
    metrics, _ = train(cfg)
    assert metrics["train/loss"] < 0.4, metrics


def test_class_weights_from_frequencies() -> None:
    """median: w = median(f) / f; sqrt: its square root; an absent class gets 0, never inf."""
    from ross.tasks.radar_segmentation import weights_from_frequencies

    f = [0.6, 0.3, 0.1, 0.0]
    np.testing.assert_allclose(weights_from_frequencies(f, "median"), [0.5, 1.0, 3.0, 0.0])
    np.testing.assert_allclose(weights_from_frequencies(f, "sqrt"), [0.5 ** 0.5, 1.0, 3.0 ** 0.5, 0.0])
    with pytest.raises(RossConfigError, match="'inverse'"):
        weights_from_frequencies(f, "inverse")
    with pytest.raises(RossConfigError, match="all zero"):
        weights_from_frequencies([0.0, 0.0], "sqrt")


def test_the_gpu_recipe_runs(data_root: Path, tmp_path: Path) -> None:
    """experiment=paper_gpu (DeepLabv3-ResNet50 + aux head, SGD, poly, mixed precision) on CPU:
    everything but the device and the precision is the recipe's."""
    cfg, metrics, objects = _run(data_root, tmp_path / "run", [
        "experiment=paper_gpu", "model.backbone=resnet50", "trainer=cpu", "trainer.precision=32",
        "trainer.check_val_every_n_epoch=1", "data.num_workers=0", "data.pin_memory=false", "input=ch3",
        "data.generate=null"])
    assert cfg.model._target_.endswith("deeplabv3") and cfg.model.aux_loss and cfg.optimizer._target_ == "torch.optim.SGD"
    assert objects["trainer"].global_step == 2 and np.isfinite(metrics["val/loss"])
    assert (tmp_path / "run" / "results.json").is_file()


@pytest.mark.parametrize("aux_weight", [0.0, 0.4, 1.0])
def test_the_aux_loss_adds_its_weighted_cross_entropy(aux_weight: float) -> None:
    """``task.aux_weight`` scales the auxiliary head's loss into the training loss (0: ignored)."""
    from ross.tasks.radar_segmentation import RadarSegTask, segmentation_loss

    g = torch.Generator().manual_seed(0)
    out = {"out": torch.randn(2, 3, 8, 8, generator=g), "aux": torch.randn(2, 3, 8, 8, generator=g)}
    mask = torch.randint(0, 3, (2, 8, 8), generator=g)
    task = RadarSegTask(torch.nn.Identity(), class_names=["a", "b", "c"], aux_weight=aux_weight)
    loss, logits = task._loss(out, mask)
    main, aux = segmentation_loss(out["out"], mask), segmentation_loss(out["aux"], mask)
    assert aux > 0 and torch.equal(logits, out["out"])
    assert loss.item() == pytest.approx(main.item() + aux_weight * aux.item(), rel=1e-6)


@pytest.mark.gpu
def test_the_gpu_trainer_trains_and_evaluates_like_the_cpu_one(data_root: Path, tmp_path: Path) -> None:
    """trainer=gpu (CUDA, 16-bit mixed precision): two steps, the results written, and the val mIoU
    of the trained weights close to a CPU run's (mixed precision and CUDA kernels differ a little)."""
    gpu = [o if o != "trainer=cpu" else "trainer=gpu" for o in tiny_overrides(data_root)]
    _, m_gpu, objects = train(compose_run("train", tmp_path / "gpu", gpu))
    assert objects["trainer"].global_step == 2 and objects["trainer"].strategy.root_device.type == "cuda"
    assert json.loads((tmp_path / "gpu" / "results.json").read_text())["miou"] == pytest.approx(m_gpu["val/mIoU"])
    _, m_cpu, _ = train(compose_run("train", tmp_path / "cpu", tiny_overrides(data_root)))
    assert m_gpu["val/loss"] == pytest.approx(m_cpu["val/loss"], rel=0.05)


def test_the_device_transform_trains_and_validates_like_the_cpu_path(data_root: Path, tmp_path: Path) -> None:
    """``data.transform_on=device`` (its hook runs on the model's device, here the CPU) trains ch3 with
    augmentation to the weights and validation results of ``transform_on=cpu``, within the
    interpolation tolerance of the two resamplers (tests/test_device_transform.py)."""
    runs = {mode: _run(data_root, tmp_path / mode, ["experiment=ch3cls3", "seed=3", f"data.transform_on={mode}"],
                       steps=3) for mode in ("cpu", "device")}
    (_, m_cpu, o_cpu), (_, m_dev, o_dev) = runs["cpu"], runs["device"]
    assert o_dev["datamodule"].datasets["train"].transform_on == "device"
    assert o_cpu["datamodule"].datasets["train"].transform_on == "cpu"
    a, b = o_cpu["task"].state_dict(), o_dev["task"].state_dict()
    worst = max((a[k].float() - b[k].float()).abs().max().item() for k in a if a[k].is_floating_point())
    assert worst < 1e-3, worst
    assert m_dev["val/loss"] == pytest.approx(m_cpu["val/loss"], rel=1e-3)
    cm_cpu, cm_dev = (np.array(json.loads((tmp_path / m / "results.json").read_text())["confusion_matrix"])
                      for m in ("cpu", "device"))
    assert cm_cpu.sum() == cm_dev.sum() and np.abs(cm_cpu - cm_dev).sum() <= 1e-3 * cm_cpu.sum()
