"""`train(cfg) -> Path`: fit one model of the `model` config group with Lightning.

`build_module(cfg)`: the model's LightningModule (`model.module._target_`) with the
optimizer of the `optimizer` group (its config in the hparams, built in
configure_optimizers: training.module);
`build_data(cfg)`: its LightningDataModule (`model.datamodule._target_`).

Trainer from `cfg.trainer`, CSV + TensorBoard loggers in the output dir, ModelCheckpoint on
the model's monitor (`model.monitor`, `model.monitor_mode` min | max; best + last),
resume from the last checkpoint (`resume=true`, or `ckpt_path=<file>`), early stopping on
the monitor (`early_stop.patience`). The best weights
are exported at the end as the model's plain torch file (`cfg.export`): for
model=affordance the file of pushaff.planning.learned, for model=segmentation | shape the
file of pushaff.perception.nets.load_net.

`finetune_from=<file>` (a Lightning .ckpt of the same model, or its exported .pt) loads
those weights before fitting; unlike resume, the optimiser and the epoch / step counts
start fresh.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import lightning as L
import torch
from hydra.utils import instantiate
from lightning.pytorch.callbacks import Callback, EarlyStopping, ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from omegaconf import DictConfig, OmegaConf

from pushaff.core.config import build, check_targets, locate
from pushaff.core.errors import ConfigError, InputFileError, MissingFileError
from training.data import check_dataset

log = logging.getLogger("training")


def _indices(cfg: DictConfig, role: str):
    """`<role>_indices`, or the union of the dataset splits named by `<role>_splits`
    (e.g. train_splits=[train,val]: fit on both, for a final fit of fixed length)."""
    if cfg.get(f"{role}_indices") is not None:
        return cfg.get(f"{role}_indices")
    splits = cfg.get(f"{role}_splits")
    if not splits:
        return None
    import numpy as np

    from training.data import open_reader

    reader = open_reader(str(cfg.data))
    missing = [s for s in splits if s not in reader.splits()]
    if missing:
        raise ConfigError(f"{role}_splits={list(splits)}: {missing} not in {cfg.data}")
    return np.concatenate([reader.split_rows(s) for s in splits]).tolist()


def build_module(cfg: DictConfig) -> L.LightningModule:
    """The LightningModule of `cfg.model` (its `module._target_`, with its loss keys) with
    the optimizer of `cfg.optimizer` (training.module)."""
    _part(cfg, "module")
    return build(cfg.model.module, net=OmegaConf.to_container(cfg.model.net, resolve=True),
                 optimizer=OmegaConf.to_container(cfg.optimizer, resolve=True))


def build_data(cfg: DictConfig) -> L.LightningDataModule:
    """The LightningDataModule of `cfg.model` (its `datamodule._target_`, with its keys)
    over `cfg.data`."""
    _part(cfg, "datamodule")
    check_targets(cfg.model.datamodule, "model.datamodule")
    make = instantiate(cfg.model.datamodule, _partial_=True)
    return make(cfg.data, batch_size=cfg.batch_size, num_workers=cfg.num_workers,
                seed=cfg.seed, train_indices=_indices(cfg, "train"),
                val_indices=_indices(cfg, "val"), chunk_cache_mb=cfg.get("chunk_cache_mb", 64))


def _part(cfg: DictConfig, part: str) -> type:
    """The class `model.<part>._target_` names (module: the LightningModule; datamodule:
    the LightningDataModule)."""
    node = cfg.model.get(part)
    if node is None or "_target_" not in node:
        raise ConfigError(f"model={cfg.model.get('name')}: no model.{part}._target_ (the "
                          f"class conf/model/<name>.yaml names)")
    return locate(str(node._target_))


def trainer_kwargs(cfg: DictConfig) -> dict:
    """lightning.Trainer keyword arguments of `cfg.trainer` (null values left out)."""
    return {k: v for k, v in OmegaConf.to_container(cfg.trainer, resolve=True).items()
            if v is not None}


def _check_data(cfg: DictConfig) -> None:
    if cfg.model.name == "pushnet":
        from training.pushnet_data import check_pushnet
        check_pushnet(cfg.get("data"))
    elif getattr(_part(cfg, "datamodule"), "mcap_ok", False):
        from training.image_data import check_source
        check_source(cfg.get("data"))
    else:
        check_dataset(cfg.get("data"), contacts=cfg.model.name == "affordance")


def finetune(module: L.LightningModule, path, name: str) -> None:
    """Load the weights of a Lightning .ckpt or an exported .pt of model `name` into
    `module` (strict: the architectures must match)."""
    from pushaff.perception.nets import checkpoint_kind, first_sentence, torch_load

    p = Path(str(path)).expanduser()
    if not p.is_file():
        raise MissingFileError(f"finetune_from not found: {p}")
    try:
        ckpt = torch_load(p, "checkpoint")
    except InputFileError as e:
        raise InputFileError(f"finetune_from={e}") from e.__cause__
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise InputFileError(f"finetune_from={p}: not a Lightning checkpoint or an exported "
                             f"net ({checkpoint_kind(ckpt)})")
    if "pytorch-lightning_version" in ckpt:
        target, state = module, ckpt["state_dict"]
        what = "Lightning checkpoint"
    else:
        fmt = ckpt.get("format")
        if name == "affordance":
            from pushaff.planning.learned import CHECKPOINT_FORMAT as expected
        else:
            from pushaff.perception.nets import net_format
            expected = net_format(name)
        if fmt != expected:
            raise InputFileError(f"finetune_from={p}: an exported {fmt!r} checkpoint, but "
                             f"model={name} needs {expected!r}")
        target, state, what = module.net, ckpt["state_dict"], f"exported {fmt}"
    try:
        target.load_state_dict(state)
    except RuntimeError as e:
        raise InputFileError(f"finetune_from={p} ({what}) does not fit model={name} with this "
                             f"model.net config (another model or other net hparams?): "
                             f"{first_sentence(e, 200)}") from e
    log.info("fine-tuning from %s (%s)", p, what)


class SaveLast(Callback):
    """Writes <dir>/last.ckpt at the end of every training epoch (after its validation)
    and at the end of fitting (a stop at max_steps may skip the epoch end).

    Lightning >= 2.6 ModelCheckpoint(save_last=True) only refreshes last.ckpt when it also
    saves a top-k checkpoint, i.e. when the monitor improved, so its last.ckpt can be many
    epochs old; resume needs the real last state."""

    def __init__(self, dirpath: Path) -> None:
        self.path = Path(dirpath) / "last.ckpt"

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        if not trainer.sanity_checking:
            trainer.save_checkpoint(self.path)

    def on_train_end(self, trainer, pl_module) -> None:
        trainer.save_checkpoint(self.path)


def early_stop(cfg: DictConfig, monitor: str, mode: str) -> list:
    """[EarlyStopping on the model's monitor] when `early_stop.patience` is set, else []."""
    es = cfg.get("early_stop") or {}
    if es.get("patience") is None:
        return []
    if int(es.patience) < 1:
        raise ConfigError(f"early_stop.patience={es.patience}: must be >= 1 (or null: off)")
    return [EarlyStopping(monitor=monitor, mode=mode, patience=int(es.patience),
                          min_delta=float(es.get("min_delta", 0.0)))]


def _resume_path(cfg: DictConfig, out: Path) -> str | None:
    if cfg.get("ckpt_path"):
        p = Path(str(cfg.ckpt_path)).expanduser()
        if not p.is_file():
            raise MissingFileError(f"ckpt_path not found: {p}")
        return str(p)
    resume = cfg.get("resume", False)
    if resume in (False, None, "false"):
        return None
    base = out if resume in (True, "true") else Path(str(resume)).expanduser()
    p = base / "checkpoints" / "last.ckpt"
    if not p.is_file():
        raise MissingFileError(f"resume: no {p}; pass hydra.run.dir=<the run's output dir> "
                                f"resume=true, resume=<run dir> or ckpt_path=<file.ckpt>")
    return str(p)


def train(cfg: DictConfig) -> Path:
    name = cfg.model.name
    _check_data(cfg)  # (an unknown model: a ConfigError first)
    out = Path(str(cfg.output_dir))
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(int(cfg.seed), workers=True)
    module, data = build_module(cfg), build_data(cfg)
    if cfg.get("finetune_from"):
        if _resume_path(cfg, out) is not None:
            raise ConfigError("finetune_from and resume / ckpt_path exclude each other")
        finetune(module, cfg.finetune_from, name)
    monitor = cfg.model.get("monitor", "val/loss")
    mode = str(cfg.model.get("monitor_mode", "min"))
    if mode not in ("min", "max"):
        raise ConfigError(f"model.monitor_mode must be min or max, got {mode!r}")
    ckpt_cb = ModelCheckpoint(dirpath=out / "checkpoints", monitor=monitor, mode=mode,
                              save_top_k=1, save_last=False, filename="best-epoch{epoch:03d}",
                              auto_insert_metric_name=False)
    # csv/version_<n>/metrics.csv, tb/version_<n>: a resumed run gets the next version
    loggers = [CSVLogger(str(out), name="csv"), TensorBoardLogger(str(out), name="tb")]
    callbacks = [ckpt_cb, SaveLast(out / "checkpoints"), *early_stop(cfg, monitor, mode)]
    trainer = L.Trainer(logger=loggers, callbacks=callbacks, default_root_dir=str(out),
                        **trainer_kwargs(cfg))
    t0 = time.perf_counter()
    trainer.fit(module, datamodule=data, ckpt_path=_resume_path(cfg, out))
    log.info("fit: %.1f s, %d epochs, %d steps", time.perf_counter() - t0,
             trainer.current_epoch, trainer.global_step)
    best = Path(ckpt_cb.best_model_path) if ckpt_cb.best_model_path else None
    if cfg.get("export") and hasattr(module, "export"):
        if best is not None and best.is_file():  # export the best weights, not the last
            state = torch.load(best, map_location="cpu", weights_only=False)["state_dict"]
            module.load_state_dict(state)
        meta = dict(model=name, dataset=str(cfg.data), epochs=trainer.current_epoch,
                    steps=trainer.global_step, source=str(best) if best else "final weights",
                    best_score=float(ckpt_cb.best_model_score)
                    if ckpt_cb.best_model_score is not None else None,
                    monitor=monitor, finetune_from=cfg.get("finetune_from"),
                    config=OmegaConf.to_yaml(cfg.model))
        if hasattr(data, "export_meta"):
            meta.update(data.export_meta())
        else:
            meta.update(size=int(data.train_set.size), extent=float(data.train_set.extent))
        export = Path(str(cfg.export))
        export.parent.mkdir(parents=True, exist_ok=True)
        module.export(export, **meta)
        log.info("exported %s (from %s)", export, meta["source"])
        if best is None:
            return export
    return best if best is not None else out
