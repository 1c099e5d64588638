"""Training of the marker U-Net (`python -m edge.train`) from the master sample (the paper's
recipe: random rectangles of random size and orientation, 256 x 256, 1024 train / 128 test) plus
drawn markers, under wide photometric augmentation, on the normalised grey input the server
feeds the model; writes a weights file and a metrics JSON into a new run folder (out/edge-train/
TIME/); shipping them is a copy to edge/unet_markers.pt and edge/unet_markers.json."""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from edge.train.data import Sample, build_dataset, folder_samples
from edge.vision.model import WEIGHTS_PATH, MarkerUNet, save_model
from edge.vision.normalise import normalise_gray


def _to_tensors(samples: list[Sample]) -> tuple[torch.Tensor, torch.Tensor]:
    """Stack samples into the model's input (N, 1, S, S): grey, normalised as the server does
    (edge.vision.normalise), and (N, 1, S, S) masks."""
    x = np.stack([normalise_gray(cv2.cvtColor(s.image_rgb, cv2.COLOR_RGB2GRAY)) for s in samples])
    y = np.stack([s.mask for s in samples]).astype(np.float32)
    return torch.from_numpy(x)[:, None].contiguous(), torch.from_numpy(y)[:, None]


def _loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Weighted BCE plus soft Dice (markers are a tiny fraction of the pixels)."""
    bce = nn.functional.binary_cross_entropy_with_logits(
        logits, target, pos_weight=torch.tensor(8.0)
    )
    p = torch.sigmoid(logits)
    dice = 1 - (2 * (p * target).sum() + 1) / (p.sum() + target.sum() + 1)
    return bce + dice


def _centres(mask: np.ndarray, min_area_px: int) -> np.ndarray:
    """Centroids (K, 2) of the connected components of a 0/1 mask that do not touch the border."""
    n, lab, stats, cents = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    h, w = mask.shape
    keep = []
    for i in range(1, n):
        x, y, bw, bh, area = stats[i]
        if area >= min_area_px and x > 0 and y > 0 and x + bw < w and y + bh < h:
            keep.append(cents[i])
    return np.array(keep, dtype=np.float64).reshape(-1, 2)


def evaluate(model: MarkerUNet, x: torch.Tensor, y: torch.Tensor) -> dict[str, float]:
    """Test IoU, marker recall and, when any marker was found, the mean/max centre error (px)
    of the whole markers found (no stand-in value when none was)."""
    model.eval()
    with torch.inference_mode():
        pred = torch.cat([torch.sigmoid(model(x[i : i + 16])) for i in range(0, len(x), 16)])
    p, t = (pred.numpy()[:, 0] > 0.5), (y.numpy()[:, 0] > 0.5)
    inter, union = np.logical_and(p, t).sum(), np.logical_or(p, t).sum()
    errors, found, total = [], 0, 0
    for pi, ti in zip(p, t, strict=True):
        true_c, pred_c = _centres(ti, 12), _centres(pi, 3)
        for c in true_c:
            total += 1
            if len(pred_c):
                d = np.linalg.norm(pred_c - c, axis=1).min()
                if d < 6:
                    found += 1
                    errors.append(d)
    metrics = {
        "test_iou": float(inter / max(union, 1)),
        "test_marker_recall": float(found / max(total, 1)),
        "test_markers": float(total),
        "test_markers_found": float(found),
    }
    if errors:
        metrics["test_centre_error_px_mean"] = float(np.mean(errors))
        metrics["test_centre_error_px_max"] = float(np.max(errors))
    return metrics


def _random_crops(x: torch.Tensor, y: torch.Tensor, crop: int, gen: torch.Generator):
    """The same random (crop x crop) window of each image and mask (cheaper steps)."""
    s = x.shape[-1]
    i, j = (int(v) for v in torch.randint(0, s - crop + 1, (2,), generator=gen))
    return x[..., i : i + crop, j : j + crop], y[..., i : i + crop, j : j + crop]


def _epoch(model, opt, sched, x, y, args, gen, bar, deadline: float) -> bool:
    """One pass over the training set; False if the deadline passed during it."""
    model.train()
    order = torch.randperm(len(x), generator=gen)
    for k in range(0, len(x), args.batch):
        idx = order[k : k + args.batch]
        xb, yb = _random_crops(x[idx], y[idx], args.crop, gen)
        loss = _loss(model(xb), yb)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        bar.update(1)
        bar.set_postfix(loss=f"{loss.item():.3f}")
        if time.perf_counter() > deadline:
            return False
    return True


def train(args: argparse.Namespace) -> dict[str, float]:
    """Build the data set, train, evaluate; return the metrics."""
    threads = torch.get_num_threads()
    torch.set_flush_denormal(True)  # tiny values late in training otherwise slow CPU steps 5x
    try:
        return _train(args)
    finally:  # leave the process as it was (train() also runs inside tests)
        torch.set_flush_denormal(False)
        torch.set_num_threads(threads)


def _train(args: argparse.Namespace) -> dict[str, float]:
    """train() without the floating-point mode switch."""
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    started = time.perf_counter()
    train_set = build_dataset(args.train, args.procedural, args.seed)
    test_master = build_dataset(args.test, 0, args.seed + 1)
    test_drawn = build_dataset(0, args.test, args.seed + 2)
    for folder in args.extra:
        train_set += folder_samples(Path(folder))
    x, y = _to_tensors(train_set)
    model = MarkerUNet()
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps = args.epochs * ((len(x) + args.batch - 1) // args.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps)
    gen = torch.Generator().manual_seed(args.seed)
    bar = tqdm(total=steps, desc="train", unit="step")
    deadline = started + args.max_minutes * 60
    for _ in range(args.epochs):
        if not _epoch(model, opt, sched, x, y, args, gen, bar, deadline):
            break  # out of time (a busy machine): keep what was learnt
    bar.close()
    metrics = {f"master_{k}": v for k, v in evaluate(model, *_to_tensors(test_master)).items()}
    metrics.update({f"drawn_{k}": v for k, v in evaluate(model, *_to_tensors(test_drawn)).items()})
    metrics["train_samples"] = float(len(x))
    metrics["train_minutes"] = (time.perf_counter() - started) / 60
    save_model(model, Path(args.out), metrics)
    return metrics


class _DefaultsShown(argparse.ArgumentDefaultsHelpFormatter):
    """Each option's default in its help, unless the help already says it in words."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, []) or "default:" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


def default_out(now: datetime | None = None) -> Path:
    """A new run folder's weights file: out/edge-train/YYYYmmdd-HHMMSS/unet_markers.pt (never
    the shipped model, which a trial run would otherwise overwrite)."""
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%d-%H%M%S")
    return Path("out") / "edge-train" / stamp / WEIGHTS_PATH.name


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options of the training command."""
    p = argparse.ArgumentParser(
        prog="python -m edge.train",
        description=__doc__,
        formatter_class=_DefaultsShown,
    )
    p.add_argument(
        "--out",
        default=None,
        help="weights file to write (default: out/edge-train/TIME/unet_markers.pt, a new run "
        f"folder; the server loads {WEIGHTS_PATH.parent.name}/{WEIGHTS_PATH.name} or weights_path)",
    )
    p.add_argument("--metrics", default=None, help="metrics JSON (default: OUT with .json)")
    p.add_argument("--train", type=int, default=1024, help="master crops for training")
    p.add_argument("--test", type=int, default=128, help="test samples (master and drawn each)")
    p.add_argument("--procedural", type=int, default=1024, help="drawn marker samples to add")
    p.add_argument(
        "--extra",
        action="append",
        default=[],
        help="folder of NAME.png/NAME_mask.png (repeatable; default: none)",
    )
    p.add_argument("--epochs", type=int, default=8, help="passes over the training set")
    p.add_argument("--batch", type=int, default=16, help="samples per step")
    p.add_argument("--crop", type=int, default=96, help="training window (px) cut from 256")
    p.add_argument("--lr", type=float, default=3e-3, help="peak learning rate (one cycle)")
    p.add_argument("--seed", type=int, default=0, help="seed of the data and the training")
    p.add_argument("--threads", type=int, default=2, help="torch threads")
    p.add_argument("--max-minutes", type=float, default=12.0, help="stop training after this")
    args = p.parse_args(argv)
    args.out = str(args.out or default_out())
    return args


def main(argv: list[str] | None = None) -> int:
    """Entry point: train and write weights + metrics."""
    args = parse_args(argv)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    metrics = train(args)
    metrics_path = Path(args.metrics or Path(args.out).with_suffix(".json"))
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    print(json.dumps(metrics, indent=2))
    print(f"wrote {args.out} and {metrics_path}", file=sys.stderr)
    shipped = WEIGHTS_PATH.with_suffix(".json")
    print(
        f"to ship them: cp {args.out} {WEIGHTS_PATH}; cp {metrics_path} {shipped}", file=sys.stderr
    )
    return 0
