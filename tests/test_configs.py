"""Every config composes: experiments with the right in_channels/num_classes, trainers, debug, sweep."""

from __future__ import annotations

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from ross.config import CONF_DIR, HYDRA_VERSION_BASE, compose

EXPECTED = {
    "ch1cls3": (1, ["ground", "bushes", "obstacles"]),
    "ch3cls3": (3, ["ground", "bushes", "obstacles"]),
    "ch1cls2_1": (1, ["ground", "obstacles+bushes"]),
    "ch3cls2_1": (3, ["ground", "obstacles+bushes"]),
    "ch1cls2_2": (1, ["ground+bushes", "obstacles"]),
    "ch3cls2_2": (3, ["ground+bushes", "obstacles"]),
}


RECIPES = {"study_cpu": "study", "paper_gpu": "paper"}


def test_the_six_experiment_files_and_the_recipes_exist() -> None:
    assert {p.stem for p in (CONF_DIR / "experiment").glob("*.yaml")} == set(EXPECTED) | set(RECIPES)


@pytest.mark.parametrize("recipe,preset", sorted(RECIPES.items()))
@pytest.mark.parametrize("experiment", ["ch1cls3", "ch3cls2_1"])
def test_recipe_composes_with_any_configuration(recipe: str, preset: str, experiment: str) -> None:
    """A recipe sets data and length, never the configuration: input= and classes= still choose it,
    and the reported model is not selected on the val split (no monitored checkpoint)."""
    frames, cls = experiment[2], experiment[3:]
    cfg = compose("train", [f"experiment={recipe}", f"input=ch{frames}", f"classes={cls}"])
    assert cfg.name == experiment and cfg.data.generate.sim.preset == preset
    assert cfg.model.in_channels == int(frames) and cfg.model.num_classes == len(EXPECTED[experiment][1])
    assert cfg.callbacks.model_checkpoint.monitor is None


@pytest.mark.parametrize("config", ["train", "eval"])
@pytest.mark.parametrize("experiment", sorted(EXPECTED))
def test_experiment_composes(config: str, experiment: str) -> None:
    extra = ["ckpt_path=x.ckpt"] if config == "eval" else []
    cfg = compose(config, [f"experiment={experiment}", "data.root=/data", *extra])
    in_ch, names = EXPECTED[experiment]
    assert cfg.name == experiment
    assert cfg.input.in_channels == in_ch == cfg.model.in_channels == cfg.input.frames
    assert list(cfg.classes.names) == names
    assert cfg.classes.num_classes == len(names) == cfg.model.num_classes
    assert list(cfg.data.classes.names) == names and cfg.data.input.frames == in_ch


def test_group_overrides_name_the_run() -> None:
    cfg = compose("train", ["model=deeplabv3", "input=ch3", "classes=cls2_1", "data.root=/d"])
    assert cfg.name == "ch3cls2_1" and cfg.model.in_channels == 3 and cfg.model.num_classes == 2


def test_train_defaults() -> None:
    cfg = compose("train", ["data.root=/d"])
    # the CPU recipe (docs/architecture.md): compact DeepLabv3, AdamW + cosine, sqrt class weights
    assert cfg.model._target_ == "ross.models.deeplabv3_compact" and cfg.model.output_stride == 4
    assert cfg.optimizer._target_ == "torch.optim.AdamW" and cfg.task.class_weights == "sqrt"
    assert cfg.optimized_metric == "val/mIoU" and cfg.seed is not None
    assert cfg.callbacks.model_checkpoint.monitor == "val/mIoU" and cfg.callbacks.last_checkpoint.filename == "last"
    assert cfg.logger.csv._target_.endswith("CSVLogger")
    assert cfg.paths.data_dir.endswith("/data") and cfg.paths.root_dir == str(CONF_DIR.parent)


#: each trainer config's settings that make it what it is (the default's length, the CPU's
#: determinism, the GPU's mixed precision, DDP's processes and sampler)
TRAINERS = {
    "default": {"accelerator": "auto", "devices": 1, "precision": "32-true", "max_steps": 300, "max_epochs": -1,
                "val_check_interval": 100, "num_sanity_val_steps": 0, "deterministic": "warn",
                "default_root_dir": "/runs/x"},
    "cpu": {"accelerator": "cpu", "devices": 1, "precision": "32-true", "deterministic": True, "max_steps": 300},
    "gpu": {"accelerator": "gpu", "devices": 1, "precision": "16-mixed", "max_steps": 300},
    "ddp": {"strategy": "ddp", "accelerator": "auto", "devices": 2, "sync_batchnorm": False,
            "use_distributed_sampler": True, "precision": "32-true"},
}


def test_every_trainer_config_is_in_the_table() -> None:
    assert {p.stem for p in (CONF_DIR / "trainer").glob("*.yaml")} == set(TRAINERS)


@pytest.mark.parametrize("trainer", sorted(TRAINERS), ids=lambda t: f"trainer-{t}")
def test_trainer_configs_compose_with_their_settings(trainer: str) -> None:
    import inspect

    import lightning as L

    cfg = compose("train", [f"trainer={trainer}", "data.root=/d", "paths.output_dir=/runs/x"])
    assert cfg.trainer._target_ == "lightning.pytorch.trainer.Trainer"
    for key, value in TRAINERS[trainer].items():
        assert cfg.trainer[key] == value, f"trainer={trainer}: {key}={cfg.trainer[key]!r}, expected {value!r}"
    # every key is a Trainer argument (a misspelt one fails only when the trainer is built, maybe on a GPU node)
    accepted = set(inspect.signature(L.Trainer.__init__).parameters)
    assert set(cfg.trainer) - {"_target_"} <= accepted, set(cfg.trainer) - {"_target_"} - accepted


def test_cpu_trainer_instantiates(tmp_path) -> None:
    cfg = compose("train", ["trainer=cpu", "data.root=/d", f"paths.output_dir={tmp_path}"])
    trainer = instantiate(cfg.trainer, logger=False, enable_progress_bar=False)
    assert trainer.max_steps == cfg.trainer.max_steps


@pytest.mark.parametrize("debug", ["fast_dev_run", "overfit"])
def test_debug_configs(debug: str) -> None:
    cfg = compose("train", [f"debug={debug}", "data.root=/d"])
    assert cfg.task_name == "debug" and cfg.trainer.accelerator == "cpu"
    assert (cfg.trainer.get("fast_dev_run") is True) == (debug == "fast_dev_run")
    assert (cfg.trainer.get("overfit_batches") == 1) == (debug == "overfit")


@pytest.mark.parametrize("logger", ["csv", "tensorboard", "many_loggers", "none"])
def test_logger_configs(logger: str) -> None:
    cfg = compose("train", [f"logger={logger}", "data.root=/d"])
    assert set(cfg.logger or {}) == {"csv": {"csv"}, "tensorboard": {"tensorboard"},
                                     "many_loggers": {"csv", "tensorboard"}, "none": set()}[logger]


@pytest.mark.parametrize("optimizer,scheduler", [("sgd", "poly"), ("adamw", "cosine"), ("sgd", "none")])
def test_optimizer_and_scheduler_are_partials(optimizer: str, scheduler: str) -> None:
    import torch

    cfg = compose("train", [f"optimizer={optimizer}", f"scheduler={scheduler}", "data.root=/d"])
    opt = instantiate(cfg.optimizer)(params=[torch.nn.Parameter(torch.zeros(1))])
    if scheduler != "none":
        total = 200  # longer than any configured warm-up
        sched = instantiate(cfg.scheduler)(opt, total_steps=total)
        lr0, peak = float(cfg.optimizer.lr), 0.0
        for _ in range(total):
            opt.step()
            sched.step()
            peak = max(peak, opt.param_groups[0]["lr"])
        assert peak > 0.9 * lr0 and opt.param_groups[0]["lr"] < lr0 * 0.05
    else:
        assert not cfg.scheduler


def _compose_sweep(overrides: list[str]):
    """``train`` with ``hparams_search=optuna`` and Hydra's node (the sweeper's settings)."""
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper",
                        reason="the sweep extra is not installed (pip install -e '.[sweep]')")
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from ross.config import register_resolvers

    register_resolvers()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), **HYDRA_VERSION_BASE):
        return hydra_compose("train", ["hparams_search=optuna", "data.root=/d", *overrides], return_hydra_config=True)


def test_optuna_sweep_config() -> None:
    cfg = _compose_sweep([])
    assert cfg.optimized_metric == "val/mIoU"
    assert cfg.hydra.sweeper.direction == "maximize" and "optimizer.lr" in cfg.hydra.sweeper.params


def _sample(space: str) -> str:
    """A value of an Optuna sweeper search space: ``interval(a, b)`` -> ``a``, ``choice(x, ...)`` -> ``x``."""
    inner = space[space.index("(") + 1: space.rindex(")")]
    return inner.split(",")[0].strip()


@pytest.mark.parametrize("optimizer", sorted(p.stem for p in (CONF_DIR / "optimizer").glob("*.yaml")))
def test_every_sweep_parameter_overrides_every_optimizer_config(optimizer: str) -> None:
    """Each trial composes the config with one value per searched key: a key that an optimizer
    config lacks ("Could not override 'optimizer.momentum'") fails every trial of the sweep."""
    params = dict(_compose_sweep([f"optimizer={optimizer}"]).hydra.sweeper.params)
    trial = [f"{key}={_sample(str(space))}" for key, space in params.items()]
    cfg = _compose_sweep([f"optimizer={optimizer}", *trial])  # raises as a trial would
    for key, value in zip(params, trial):
        assert float(OmegaConf.select(cfg, key)) == float(value.split("=", 1)[1]), key


def test_each_program_has_its_own_config_root_and_groups() -> None:
    from ross.config import config_root

    assert config_root("train") == CONF_DIR and config_root("labels") == CONF_DIR / "labels"
    assert config_root("sim") == CONF_DIR / "sim"
    # the twin's presets and the label groups are not training groups
    assert not (CONF_DIR / "preset").exists() and not (CONF_DIR / "labels.yaml").exists()
    assert {p.name for p in (CONF_DIR / "labels").iterdir() if p.is_dir()} == {"source", "odometry", "lidar_labels",
                                                                             "projection", "refine"}
    assert compose("sim", ["preset=quick", "out_dir=x"]).preset_name == "quick"


def test_the_data_configs_generate_node_is_the_labels_config_composed_by_hydra(tmp_path) -> None:
    from omegaconf import OmegaConf

    from ross.datasets.labelgen.config import compose_labels, require_complete

    data = OmegaConf.to_container(compose("train", ["data=twin", f"paths.data_dir={tmp_path}",
                                                    "labels/odometry@data.generate.odometry=kiss_icp",
                                                    "data.generate.projection.valid_dilation_px=2"]).data,
                                  resolve=True)
    alone = compose_labels([f"raw_dir={tmp_path}", f"out_dir={tmp_path}", "odometry=kiss_icp",
                            "projection.valid_dilation_px=2", "source.extrinsics=calibrated"])
    node = require_complete(data["generate"])
    assert set(node) == set(alone)
    for key in ("source", "odometry", "lidar_labels", "projection", "accumulate", "radar", "grid", "report"):
        assert node[key] == alone[key], key
    with pytest.raises(Exception, match="lacks projection"):
        require_complete({k: v for k, v in node.items() if k != "projection"})
