"""The one helper that moves link-frame points and normals, against a plain loop."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae.transforms import transform_normals, transform_points


def random_frames(b: int, c: int, generator: torch.Generator) -> torch.Tensor:
    """``(B, C, 3, 4)`` proper rotations (QR of random matrices) and random translations."""
    q, r = torch.linalg.qr(torch.randn(b, c, 3, 3, generator=generator, dtype=torch.float64))
    q = q * torch.sign(torch.diagonal(r, dim1=-2, dim2=-1))[..., None, :]
    q = q * torch.sign(torch.linalg.det(q))[..., None, None]
    return torch.cat([q, torch.randn(b, c, 3, 1, generator=generator, dtype=torch.float64)], -1)


def loop(frames, points, link, rotate_only=False):
    """The definition, one point at a time: R @ p (+ t) with the point's own link frame."""
    b = frames.shape[0]
    shared = points.dim() == 2
    out = []
    for i in range(b):
        rows = []
        for n in range(points.shape[-2] if points.dim() <= 3 else points.shape[1]):
            c = n if link is None else int(link[n] if link.dim() == 1 else link[i, n])
            rot, t = frames[i, c, :, :3], frames[i, c, :, 3]
            p = points[n] if shared else points[i, n]
            moved = p @ rot.T if rotate_only else p @ rot.T + t
            rows.append(moved)
        out.append(torch.stack(rows))
    return torch.stack(out)


@pytest.mark.parametrize("case", ["shared", "per-batch link", "one per link", "K per entry"])
def test_points_and_normals_match_a_plain_loop(case):
    g = torch.Generator().manual_seed(0)
    frames = random_frames(3, 4, g)
    if case == "shared":
        points, link = torch.randn(6, 3, generator=g, dtype=torch.float64), torch.tensor([0, 3, 3, 1, 2, 0])
    elif case == "per-batch link":
        points, link = torch.randn(3, 6, 3, generator=g, dtype=torch.float64), torch.randint(0, 4, (3, 6), generator=g)
    elif case == "one per link":
        points, link = torch.randn(4, 3, generator=g, dtype=torch.float64), None
    else:
        points, link = torch.randn(3, 5, 2, 3, generator=g, dtype=torch.float64), torch.randint(0, 4, (3, 5), generator=g)
    if points.dim() == 4:
        expected = torch.stack([loop(frames, points[:, :, k], link) for k in range(2)], 2)
        expected_n = torch.stack([loop(frames, points[:, :, k], link, True) for k in range(2)], 2)
    else:
        expected, expected_n = loop(frames, points, link), loop(frames, points, link, True)
    assert torch.allclose(transform_points(frames, points, link), expected, atol=1e-12)
    assert torch.allclose(transform_normals(frames, points, link), expected_n, atol=1e-12)
