"""Small U-Net marker detector (after Ronneberger et al. 2015, U-Net), and its weights file."""

from __future__ import annotations

from pathlib import Path
from typing import cast

import torch
from torch import nn

from edge.errors import ModelLoadError

WEIGHTS_PATH = Path(__file__).parents[1] / "unet_markers.pt"  # edge/unet_markers.pt
DEFAULT_CHANNELS = (8, 16, 32, 64)
DEFAULT_IN_CHANNELS = 1  # the normalised grey image (edge.vision.normalise)


def _block(in_ch: int, out_ch: int) -> nn.Sequential:
    """Two 3x3 conv + batch-norm + ReLU layers."""
    return nn.Sequential(
        nn.Conv2d(in_ch, out_ch, 3, padding=1, bias=False),
        nn.BatchNorm2d(out_ch),
        nn.ReLU(inplace=True),
        nn.Conv2d(out_ch, out_ch, 3, padding=1, bias=False),
        nn.BatchNorm2d(out_ch),
        nn.ReLU(inplace=True),
    )


class MarkerUNet(nn.Module):
    """U-Net that maps a normalised grey image (N, 1, H, W) in [-1, 1] to marker logits
    (N, 1, H, W)."""

    def __init__(
        self, channels: tuple[int, ...] = DEFAULT_CHANNELS, in_channels: int = DEFAULT_IN_CHANNELS
    ) -> None:
        super().__init__()
        self.channels = tuple(channels)
        self.in_channels = int(in_channels)
        ins = (self.in_channels, *self.channels[:-1])
        self.down = nn.ModuleList(_block(i, o) for i, o in zip(ins, self.channels, strict=True))
        pairs = list(zip(self.channels[:-1], self.channels[1:], strict=True))
        self.up = nn.ModuleList(nn.ConvTranspose2d(hi, lo, 2, stride=2) for lo, hi in pairs)
        self.merge = nn.ModuleList(_block(2 * lo, lo) for lo, _ in pairs)
        self.head = nn.Conv2d(self.channels[0], 1, 1)

    @property
    def stride(self) -> int:
        """Input sizes must be multiples of this."""
        return 2 ** (len(self.channels) - 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Marker logits, same spatial size as the input."""
        skips = []
        for i, block in enumerate(self.down):
            x = block(x)
            if i < len(self.down) - 1:
                skips.append(x)
                x = nn.functional.max_pool2d(x, 2)
        for i in reversed(range(len(self.up))):
            x = self.merge[i](torch.cat([self.up[i](x), skips[i]], dim=1))
        return self.head(x)


def _fold(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> nn.Conv2d:
    """A convolution equal to conv followed by bn in eval mode."""
    mean = cast(torch.Tensor, bn.running_mean)
    var = cast(torch.Tensor, bn.running_var)
    scale = bn.weight / torch.sqrt(var + bn.eps)
    kernel = cast(tuple[int, int], conv.kernel_size)
    padding = cast(tuple[int, int], conv.padding)
    fused = nn.Conv2d(conv.in_channels, conv.out_channels, kernel, padding=padding, bias=True)
    fused.weight.data = conv.weight.data * scale[:, None, None, None]
    bias = conv.bias.data if conv.bias is not None else torch.zeros_like(mean)
    cast(torch.Tensor, fused.bias).data = (bias - mean) * scale + bn.bias
    return fused


def fuse_batchnorm(model: MarkerUNet) -> MarkerUNet:
    """Fold every batch-norm into its convolution (inference only; about a quarter faster)."""
    model.eval()
    with torch.no_grad():
        for seq in [*model.down, *model.merge]:
            layers = list(seq)
            out: list[nn.Module] = []
            i = 0
            while i < len(layers):
                if (
                    isinstance(layers[i], nn.Conv2d)
                    and i + 1 < len(layers)
                    and isinstance(layers[i + 1], nn.BatchNorm2d)
                ):
                    out.append(_fold(layers[i], layers[i + 1]))
                    i += 2
                else:
                    out.append(layers[i])
                    i += 1
            for name in list(seq._modules):
                del seq._modules[name]
            for j, layer in enumerate(out):
                seq.add_module(str(j), layer)
    return model


def save_model(model: MarkerUNet, path: Path, metrics: dict[str, float] | None = None) -> None:
    """Write the weights and the architecture to `path`."""
    payload = {
        "channels": list(model.channels),
        "in_channels": model.in_channels,
        "state_dict": model.state_dict(),
    }
    payload["metrics"] = dict(metrics or {})
    torch.save(payload, path)


def load_model(path: Path = WEIGHTS_PATH) -> MarkerUNet:
    """Load the shipped marker model for inference; ModelLoadError if missing or corrupt."""
    if not path.is_file():
        raise ModelLoadError(f"marker model weights not found: {path} (run `python -m edge.train`)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
        channels = tuple(int(c) for c in payload["channels"])
        in_channels = int(payload.get("in_channels", 3))  # files without it are RGB models
        model = MarkerUNet(channels, in_channels)
        model.load_state_dict(payload["state_dict"])
    except Exception as exc:  # torch raises many types for a bad file
        raise ModelLoadError(f"marker model weights unreadable: {path}: {exc}") from exc
    if in_channels != DEFAULT_IN_CHANNELS:
        raise ModelLoadError(
            f"marker model {path} takes {in_channels} input channels; this server feeds it "
            f"{DEFAULT_IN_CHANNELS} (a normalised grey image): retrain with `python -m edge.train`"
        )
    fused = fuse_batchnorm(model.eval())
    with torch.no_grad():  # denormal weights make CPU convolutions crawl; they change nothing
        for p in fused.parameters():
            p.masked_fill_(p.abs() < 1e-30, 0.0)
    fused.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    return fused
