"""HelipadNet: a compact single-class, anchor-free, YOLO-style detector for a CPU.

Backbone: five stride-2 conv stages (each a 3x3 conv and one bottleneck residual block), BatchNorm and
LeakyReLU. Neck: an FPN top-down path onto strides 8, 16 and 32. Head: per stride, a 3x3 conv and a 1x1
conv predicting 5 numbers per cell: an objectness logit (trained towards the IoU of the cell's box, as in
YOLOv8's IoU-aware scores) and the distances (left, top, right, bottom) from the cell centre to the box
edges, in strides, through a softplus. Simplified against YOLOv8: one class, no DFL bins, no
task-aligned assigner (a centre-prior assignment lives in the trainer), no CSP blocks: small enough to
train in minutes and infer in a few milliseconds on two CPU threads.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from companion.perception.config import STRIDES_PX, DetectorConfig

OBJ_PRIOR_BIAS = -4.6  # sigmoid(-4.6) ~ 0.01: few cells hold an object, start the scores low


class ConvBnAct(nn.Sequential):
    def __init__(self, c_in: int, c_out: int, k: int = 3, stride: int = 1) -> None:
        super().__init__(
            nn.Conv2d(c_in, c_out, k, stride, k // 2, bias=False),
            nn.BatchNorm2d(c_out),
            nn.LeakyReLU(0.1, inplace=True),
        )


class Bottleneck(nn.Module):
    """x + conv3x3(conv1x1(x)), halving the channels in between."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.reduce = ConvBnAct(c, max(c // 2, 4), 1)
        self.expand = ConvBnAct(max(c // 2, 4), c, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.expand(self.reduce(x))


class HelipadNet(nn.Module):
    """forward(images (B,3,S,S) float in [0,1], RGB) -> list of (B,5,S/s,S/s) raw maps for s in 8,16,32."""

    def __init__(self, cfg: DetectorConfig) -> None:
        super().__init__()
        w = cfg.widths
        n = cfg.neck_channels
        self.stem = ConvBnAct(3, w[0], 3, 2)
        self.stage1 = nn.Sequential(ConvBnAct(w[0], w[1], 3, 2), Bottleneck(w[1]))
        self.stage2 = nn.Sequential(ConvBnAct(w[1], w[2], 3, 2), Bottleneck(w[2]))  # stride 8
        self.stage3 = nn.Sequential(ConvBnAct(w[2], w[3], 3, 2), Bottleneck(w[3]))  # stride 16
        self.stage4 = nn.Sequential(ConvBnAct(w[3], w[4], 3, 2), Bottleneck(w[4]))  # stride 32
        self.lateral = nn.ModuleList([ConvBnAct(c, n, 1) for c in (w[2], w[3], w[4])])
        self.smooth = nn.ModuleList([ConvBnAct(n, n, 3) for _ in range(2)])
        self.heads = nn.ModuleList(
            [nn.Sequential(ConvBnAct(n, n, 3), nn.Conv2d(n, 5, 1)) for _ in STRIDES_PX]
        )
        for head in self.heads:
            nn.init.constant_(head[-1].bias, 0.0)
            with torch.no_grad():
                head[-1].bias[0] = OBJ_PRIOR_BIAS

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        c3 = self.stage2(self.stage1(self.stem(x)))
        c4 = self.stage3(c3)
        c5 = self.stage4(c4)
        p5 = self.lateral[2](c5)
        p4 = self.smooth[1](self.lateral[1](c4) + F.interpolate(p5, scale_factor=2.0, mode="nearest"))
        p3 = self.smooth[0](self.lateral[0](c3) + F.interpolate(p4, scale_factor=2.0, mode="nearest"))
        return [head(p) for head, p in zip(self.heads, (p3, p4, p5), strict=True)]


def cell_centres(size_px: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Centres (N,2) of every cell of every level, in input px, and each cell's stride (N,), level-major."""
    centres, strides = [], []
    for s in STRIDES_PX:
        g = size_px // s
        ys, xs = torch.meshgrid(
            torch.arange(g, dtype=torch.float32), torch.arange(g, dtype=torch.float32), indexing="ij"
        )
        centres.append(torch.stack([(xs.reshape(-1) + 0.5) * s, (ys.reshape(-1) + 0.5) * s], dim=1))
        strides.append(torch.full((g * g,), float(s)))
    return torch.cat(centres), torch.cat(strides)


def flatten_outputs(maps: list[torch.Tensor]) -> torch.Tensor:
    """List of (B,5,H,W) -> (B,N,5) in the cell order of :func:`cell_centres`."""
    return torch.cat([m.flatten(2).transpose(1, 2) for m in maps], dim=1)


def decode_boxes(raw: torch.Tensor, centres: torch.Tensor, strides: torch.Tensor) -> torch.Tensor:
    """Raw (B,N,5) -> corner boxes (B,N,4) in input px from the softplus distances."""
    dist = F.softplus(raw[..., 1:5]) * strides[None, :, None]
    cx, cy = centres[None, :, 0], centres[None, :, 1]
    return torch.stack([cx - dist[..., 0], cy - dist[..., 1], cx + dist[..., 2], cy + dist[..., 3]], dim=-1)
