"""`train(cfg) -> Path`: fit one model of the `model` config group with Lightning.

Trainer from `cfg.trainer`, CSV + TensorBoard loggers in the output dir, ModelCheckpoint on
the model's monitor (best + last), resume from the last checkpoint (`resume=true`, or
`ckpt_path=<file>`). For model=affordance the best weights are exported at the end as the
plain torch file of pushaff.learned_affordance (`cfg.export`).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from omegaconf import DictConfig, OmegaConf

from training.data import AffordanceDataModule, check_dataset

log = logging.getLogger("training")


def _affordance(cfg: DictConfig):
    from training.affordance_module import AffordanceModule

    m = cfg.model
    module = AffordanceModule(net=OmegaConf.to_container(m.net, resolve=True),
                              lr=float(cfg.optimizer.lr),
                              weight_decay=float(cfg.optimizer.get("weight_decay", 0.0)),
                              loss=m.get("loss", "huber"),
                              huber_delta=float(m.get("huber_delta", 1.0)))
    data = AffordanceDataModule(cfg.data, batch_size=cfg.batch_size,
                                num_workers=cfg.num_workers, seed=cfg.seed,
                                train_indices=cfg.get("train_indices"),
                                val_indices=cfg.get("val_indices"),
                                chunk_cache_mb=cfg.get("chunk_cache_mb", 64))
    return module, data


MODELS = {"affordance": _affordance}  # model.name -> (LightningModule, LightningDataModule)


def _resume_path(cfg: DictConfig, out: Path) -> str | None:
    if cfg.get("ckpt_path"):
        p = Path(str(cfg.ckpt_path)).expanduser()
        if not p.is_file():
            raise FileNotFoundError(f"ckpt_path not found: {p}")
        return str(p)
    resume = cfg.get("resume", False)
    if resume in (False, None, "false"):
        return None
    base = out if resume in (True, "true") else Path(str(resume)).expanduser()
    p = base / "checkpoints" / "last.ckpt"
    if not p.is_file():
        raise FileNotFoundError(f"resume: no {p}; pass hydra.run.dir=<the run's output dir> "
                                f"resume=true, resume=<run dir> or ckpt_path=<file.ckpt>")
    return str(p)


def train(cfg: DictConfig) -> Path:
    name = cfg.model.name
    if name not in MODELS:
        raise ValueError(f"model={name}: unknown (known: {', '.join(sorted(MODELS))})")
    check_dataset(cfg.get("data"))
    out = Path(str(cfg.output_dir))
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(int(cfg.seed), workers=True)
    module, data = MODELS[name](cfg)
    monitor = cfg.model.get("monitor", "val/loss")
    ckpt_cb = ModelCheckpoint(dirpath=out / "checkpoints", monitor=monitor, mode="min",
                              save_top_k=1, save_last=True, filename="best-epoch{epoch:03d}",
                              auto_insert_metric_name=False)
    # csv/version_<n>/metrics.csv, tb/version_<n>: a resumed run gets the next version
    loggers = [CSVLogger(str(out), name="csv"), TensorBoardLogger(str(out), name="tb")]
    kwargs = {k: v for k, v in OmegaConf.to_container(cfg.trainer, resolve=True).items()
              if v is not None}
    trainer = L.Trainer(logger=loggers, callbacks=[ckpt_cb], default_root_dir=str(out),
                        **kwargs)
    t0 = time.perf_counter()
    trainer.fit(module, datamodule=data, ckpt_path=_resume_path(cfg, out))
    # ModelCheckpoint writes last.ckpt at validation time only; a run that stops between
    # validations (max_steps, max_time) must still resume from where it stopped
    trainer.save_checkpoint(out / "checkpoints" / "last.ckpt")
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
                    size=int(data.train_set.size), extent=float(data.train_set.extent),
                    config=OmegaConf.to_yaml(cfg.model))
        export = Path(str(cfg.export))
        export.parent.mkdir(parents=True, exist_ok=True)
        module.export(export, **meta)
        log.info("exported %s (from %s)", export, meta["source"])
        if best is None:
            return export
    return best if best is not None else out
