"""``GripperDataModule``: on-the-fly or fixed-size (cloud, joints) data for any gripper.

Batches are the unit of data: batch ``i`` of a stream is a pure function of
``(seed, stream, i)``, generated in whichever dataloader worker receives index ``i``.
The index stream lives in the main process (:class:`StreamSampler`), so

* every DDP rank and worker gets different batches (rank ``r`` of ``W`` takes global
  indices ``r, r + W, r + 2W, ...``), reproducibly from one seed, whatever the number
  of workers;
* a run resumed from a checkpoint continues the stream where it stopped (the number of
  batches consumed is part of the checkpoint), instead of replaying it.

Modes:

* on the fly (``num_samples=None``): a fresh batch every training step;
  ``batches_per_epoch`` batches form an epoch.
* fixed size (``num_samples=M``): ``M`` pairs generated once and split
  ``1 - holdout_fraction`` / ``holdout_fraction`` (the paper: M = 30,000, 80/20); the
  held-out part is the validation and the test set; training batches are reshuffled
  every epoch.

Validation and test sets are fixed and seeded in both modes. Each batch is a dict with
``points`` ``(B, N, 3)`` metres and ``joints`` ``(B, J)`` radians.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Iterator, Literal

import lightning as L
import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from ..errors import GripperError
from ..gripper.gripper import Gripper, load_gripper
from ..gripper.registry import DEFAULT_GRIPPER
from .cloud_files import Frame, model_clouds, read_clouds
from .input_checks import UNITS
from .point_clouds import CloudKind
from .sampling import PairSampler, seeded_generator
from .preparation import ScenePreparation
from .sensor import Sensor

TRAIN, VAL, TEST, FIXED, SHUFFLE, EVALUATE, NOISE = range(7)  # random streams (seeded_generator keys)


CHUNK_SAMPLES = 512
"""Pairs generated in one go: small batches are drawn ``CHUNK_SAMPLES // batch_size`` at a time
(:meth:`PairSampler.sample_batches`), which halves the data's cost at batch 64."""


def chunk_batches(batch_size: int) -> int:
    """How many batches of ``batch_size`` pairs one chunk holds (at least 1)."""
    return max(1, CHUNK_SAMPLES // batch_size)


class OnTheFlyBatches(Dataset):
    """Map-style dataset whose item ``i`` is training batch ``i``, generated on demand.

    Item ``i`` is a pure function of ``(seed, i)`` however it is computed: a miss draws it
    together with the items this reader will ask for next, ``i + stride``, ``i + 2 stride``, ...
    (``stride``: the ranks times the dataloader workers, whose index streams interleave), and
    keeps those for their turn. A guess that is wrong (a resume, a changed worker count) only
    costs a fresh draw.
    """

    def __init__(self, sampler: PairSampler, batch_size: int, seed: int, stride: int = 1):
        self.sampler, self.batch_size, self.seed, self.stride = sampler, batch_size, seed, stride
        self.chunk = chunk_batches(batch_size)
        self._ready: dict[int, dict[str, torch.Tensor]] = {}

    def __len__(self) -> int:  # unbounded stream; the index sampler decides what is drawn
        return 2**62

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        batch = self._ready.pop(index, None)
        if batch is None:
            indices = [index + j * self.stride for j in range(self.chunk)]
            batches = self.sampler.sample_batches(self.batch_size, [seeded_generator(self.seed, TRAIN, i)
                                                                    for i in indices])
            self._ready = dict(zip(indices[1:], batches[1:]))
            batch = batches[0]
        return batch


class ShuffledBatches(Dataset):
    """Item ``i`` is batch ``i % per_epoch`` of epoch ``i // per_epoch`` of fixed tensors, reshuffled per epoch.

    ``per_epoch`` is rounded down to a multiple of ``world_size`` so that the ranks'
    interleaved indices (see :class:`StreamSampler`) tile each epoch exactly.
    """

    def __init__(self, data: dict[str, torch.Tensor], batch_size: int, seed: int, world_size: int = 1):
        self.data, self.batch_size, self.seed = data, batch_size, seed
        self.size = len(data["joints"])
        self.per_epoch = max(self.size // batch_size // world_size, 1) * world_size
        self._perm: tuple[int, torch.Tensor] | None = None

    def __len__(self) -> int:
        return 2**62

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        epoch, i = divmod(index, self.per_epoch)
        if self._perm is None or self._perm[0] != epoch:
            self._perm = (epoch, torch.randperm(self.size, generator=seeded_generator(self.seed, SHUFFLE, epoch)))
        rows = self._perm[1][i * self.batch_size:(i + 1) * self.batch_size]
        return {k: v[rows] for k, v in self.data.items()}


class FixedBatches(Dataset):
    """Consecutive batches of fixed tensors (validation, test, prediction)."""

    def __init__(self, data: dict[str, torch.Tensor], batch_size: int):
        self.data, self.batch_size = data, batch_size

    def __len__(self) -> int:
        return math.ceil(len(next(iter(self.data.values()))) / self.batch_size)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        sl = slice(index * self.batch_size, (index + 1) * self.batch_size)
        return {k: v[sl] for k, v in self.data.items()}


class StreamSampler(DistributedSampler):
    """Yields the global batch indices of one rank for the current epoch.

    It subclasses ``DistributedSampler`` only so that Lightning recognises it as
    already distributed and does not wrap it; rank and world size are passed in.

    Args:
        position: callable returning how many batches this rank has consumed so far.
        per_epoch: global batches per epoch; each rank takes ``per_epoch // world_size``.
    """

    def __init__(self, position: Callable[[], int], per_epoch: int, rank: int = 0, world_size: int = 1):
        self.position, self.rank, self.world_size = position, rank, world_size
        self.local_per_epoch = max(per_epoch // world_size, 1)
        self.epoch = 0

    def __len__(self) -> int:
        return self.local_per_epoch

    def __iter__(self) -> Iterator[int]:
        start = self.position()
        stop = (start // self.local_per_epoch + 1) * self.local_per_epoch
        for local in range(start, stop):
            yield local * self.world_size + self.rank


class GripperDataModule(L.LightningDataModule):
    """(cloud, joints) batches for one gripper.

    Args:
        gripper: built-in name or folder path of the gripper plugin.
        cloud: point cloud kind: ``dense``, ``handprint`` or ``cluster``.
        num_points: points per cloud ``N``.
        batch_size: pairs per training batch.
        eval_batch_size: pairs per validation and test batch: the figures do not depend on it,
            and fewer, larger batches evaluate faster (docs/training.md, "The real loop").
        num_samples: ``None`` for on-the-fly training data; ``M`` for the paper's fixed-size mode.
        holdout_fraction: fixed-size mode: share of ``M`` held out for validation/test.
        batches_per_epoch: on-the-fly mode: global training batches per epoch.
        val_size, test_size: on-the-fly mode: pairs in the fixed validation and test sets.
        delta: self-collision threshold (metres); default: the manifest's ``collision.delta``.
        seed: the one seed every stream derives from.
        num_workers: dataloader worker processes (0 = generate in the main process).
        path: ``predict`` only: the clouds to answer, in ``units``: a ``.npy`` / ``.npz`` of
            ``(N, P, 3)`` or ``(P, 3)``, a ``.ply`` or ``.pcd``, a ROS bag, or a folder of them
            (:func:`~gripper_cvae.data.cloud_files.read_clouds`). Any point count: each cloud
            loses its NaN points and is resampled to the model's (:func:`~gripper_cvae.data.cloud_files.resample`).
        units: ``predict`` only: ``m`` or ``mm``, the unit of the clouds in ``path``.
        topic: ``predict`` only: the ``sensor_msgs/PointCloud2`` topic of a ROS bag (needed
            when the bag has more than one).
        scene: ``predict`` only: the scene preparation of every cloud before it is resampled (a crop,
            a voxel grid, the table's plane, outliers), e.g. ``--data.scene.plane_mm 5
            --data.scene.voxel_mm 3`` (:class:`~gripper_cvae.data.preparation.ScenePreparation`).
        sensor: sensor-like corruption of every cloud (training, validation and test), e.g.
            ``--data.sensor.noise_mm 1 --data.sensor.view true`` (:class:`~gripper_cvae.data.sensor.Sensor`).
        uniform_share: share of the training clouds whose points are area-uniform random on each
            link rather than evenly spread (as other samplers and sensors give them); validation
            and test clouds stay evenly spread, so that the figures compare across configs.
        layouts: training clouds come from this many cell layouts (the seed's own and others,
            one drawn per batch: :class:`PairSampler`), so that the model does not learn one
            sampler's cells; validation and test keep the seed's own layout.
    """

    def __init__(self, gripper: str | Path = DEFAULT_GRIPPER, cloud: str = "dense", num_points: int = 512,
                 batch_size: int = 500, eval_batch_size: int = 500, num_samples: int | None = None,
                 holdout_fraction: float = 0.2, batches_per_epoch: int = 100, val_size: int = 2000,
                 test_size: int = 2000,
                 delta: float | None = None, seed: int = 0, num_workers: int = 0, path: str | None = None,
                 units: Literal["m", "mm"] = "m", topic: str | None = None, scene: ScenePreparation | None = None,
                 sensor: Sensor | None = None,
                 uniform_share: float = 0.0, layouts: int = 1):
        super().__init__()
        if cloud not in {k.value for k in CloudKind}:
            raise GripperError(f"data.cloud must be one of {[k.value for k in CloudKind]}, got {cloud!r}")
        for name, value in (("num_points", num_points), ("batch_size", batch_size),
                            ("batches_per_epoch", batches_per_epoch), ("val_size", val_size),
                            ("test_size", test_size), *((("num_samples", num_samples),) if num_samples is not None
                                                        else ())):
            if value < 1:
                raise GripperError(f"data.{name} must be at least 1, got {value}")
        if num_workers < 0:
            raise GripperError(f"data.num_workers must be 0 or more, got {num_workers}")
        gripper = str(gripper)  # hyperparameters must load with torch.load(weights_only=True)
        self.sensor, self.scene = sensor or Sensor(), scene or ScenePreparation()
        self.save_hyperparameters(ignore=["sensor", "scene"])
        self.hparams["sensor"] = self.sensor.to_dict()  # plain values, for the same reason
        self.hparams["scene"] = self.scene.to_dict()
        self.gripper_spec = gripper
        self.cloud, self.num_points, self.batch_size = cloud, num_points, batch_size
        if eval_batch_size < 1:
            raise GripperError(f"data.eval_batch_size must be at least 1, got {eval_batch_size}")
        self.eval_batch_size = eval_batch_size
        self.num_samples, self.holdout_fraction = num_samples, holdout_fraction
        self.batches_per_epoch, self.val_size, self.test_size = batches_per_epoch, val_size, test_size
        self.delta, self.seed, self.num_workers, self.path = delta, seed, num_workers, path
        if not 0.0 <= uniform_share <= 1.0:
            raise GripperError(f"data.uniform_share must be in [0, 1], got {uniform_share}")
        if uniform_share and num_samples is not None:
            raise GripperError("data.uniform_share applies to on-the-fly training data; the fixed-size mode "
                               "(data.num_samples) draws its clouds once: leave uniform_share at 0")
        self.uniform_share = uniform_share
        if layouts < 1:
            raise GripperError(f"data.layouts must be at least 1, got {layouts}")
        if layouts > 1 and num_samples is not None:
            raise GripperError("data.layouts applies to on-the-fly training data; the fixed-size mode "
                               "(data.num_samples) draws its clouds once: leave layouts at 1")
        self.layouts = layouts
        if units not in UNITS:
            raise GripperError(f"data.units must be one of {sorted(UNITS)}, got {units!r}")
        self.units, self.topic = units, topic
        self.frames: list[Frame] = []  # predict: the clouds as read (labels, stamps, counts)
        self.consumed = 0  # training batches this rank has consumed (checkpointed)
        self._sampler: PairSampler | None = None  # validation, test (evenly spread clouds)
        self._train_sampler: PairSampler | None = None  # training, when uniform_share > 0 or layouts > 1
        self._train: dict[str, torch.Tensor] | None = None  # fixed-size mode only
        self._val: dict[str, torch.Tensor] | None = None
        self._test: dict[str, torch.Tensor] | None = None

    @property
    def gripper(self) -> Gripper:
        return self.pair_sampler.gripper

    @property
    def pair_sampler(self) -> PairSampler:
        if self._sampler is None:
            self._sampler = PairSampler(load_gripper(self.gripper_spec), self.cloud, self.num_points, self.delta,
                                        surface_seed=self.seed, sensor=self.sensor)
        return self._sampler

    @property
    def train_pair_sampler(self) -> PairSampler:
        """The training stream's sampler: :attr:`pair_sampler` unless ``uniform_share`` > 0 or ``layouts`` > 1."""
        if not self.uniform_share and self.layouts == 1:
            return self.pair_sampler
        if self._train_sampler is None:
            self._train_sampler = PairSampler(self.gripper, self.cloud, self.num_points, self.delta,
                                              surface_seed=self.seed, sensor=self.sensor,
                                              uniform_share=self.uniform_share, layouts=self.layouts)
        return self._train_sampler

    def prepare_data(self) -> None:
        load_gripper(self.gripper_spec)  # fetch and cache assets once, on one process per node

    def setup(self, stage: str | None = None) -> None:
        if self._val is not None:
            return
        if self.num_samples is None:
            self._val = self._generate(self.val_size, VAL)
            self._test = self._generate(self.test_size, TEST)
        else:
            data = self._generate(self.num_samples, FIXED)
            n_train = int(round(self.num_samples * (1 - self.holdout_fraction)))
            if n_train < self.batch_size or n_train >= self.num_samples:
                raise ValueError(f"num_samples={self.num_samples} with holdout_fraction={self.holdout_fraction} "
                                 f"leaves {n_train} training pairs; need at least batch_size={self.batch_size} "
                                 f"and a non-empty held-out set")
            self._train = {k: v[:n_train] for k, v in data.items()}
            self._val = self._test = {k: v[n_train:] for k, v in data.items()}

    def _generate(self, n: int, stream: int) -> dict[str, torch.Tensor]:
        """``n`` pairs, generated in batches of ``batch_size``, batch ``i`` from ``(seed, stream, i)``."""
        full, rest = divmod(n, self.batch_size)
        step = chunk_batches(self.batch_size)
        batches = [b for first in range(0, full, step) for b in self.pair_sampler.sample_batches(
            self.batch_size, [seeded_generator(self.seed, stream, i) for i in range(first, min(first + step, full))])]
        if rest:
            batches.append(self.pair_sampler.sample(rest, seeded_generator(self.seed, stream, full)))
        return {k: torch.cat([b[k] for b in batches]) for k in batches[0]}

    def _loader(self, dataset: Dataset, sampler=None) -> DataLoader:
        return DataLoader(dataset, batch_size=None, sampler=sampler, num_workers=self.num_workers,
                          persistent_workers=self.num_workers > 0, worker_init_fn=_one_thread)

    def train_dataloader(self) -> DataLoader:
        self.setup("fit")
        rank, world = (self.trainer.global_rank, self.trainer.world_size) if self.trainer else (0, 1)
        if self._train is None:
            dataset = OnTheFlyBatches(self.train_pair_sampler, self.batch_size, self.seed,
                                      stride=world * max(self.num_workers, 1))
            per_epoch = self.batches_per_epoch
        else:
            dataset = ShuffledBatches(self._train, self.batch_size, self.seed, world)
            per_epoch = dataset.per_epoch
        return self._loader(dataset, StreamSampler(lambda: self.consumed, per_epoch, rank, world))

    def val_dataloader(self) -> DataLoader:
        self.setup("validate")
        return self._loader(FixedBatches(self._val, self.eval_batch_size))

    def test_dataloader(self) -> DataLoader:
        self.setup("test")
        return self._loader(FixedBatches(self._test, self.eval_batch_size))

    def predict_dataloader(self) -> DataLoader:
        if self.path is None:
            raise GripperError("predict needs clouds: pass --data.path with a cloud file (.npy, .npz, .ply, .pcd), "
                               "a ROS bag or a folder of them")
        module = self.trainer.lightning_module if self.trainer is not None else None
        n = module.hparams.num_points if module is not None else self.num_points  # the model's count
        self.frames = [self.scene.prepare(frame) for frame in read_clouds(self.path, self.units, self.topic)]
        points = model_clouds([f.points for f in self.frames], n)[0]  # the Python API's rule, the same seeds
        return DataLoader(FixedBatches({"points": points}, self.batch_size), batch_size=None)

    def on_after_batch_transfer(self, batch, dataloader_idx: int):
        if self.trainer is not None and self.trainer.training:
            self.consumed += 1
        return batch

    def state_dict(self) -> dict:
        return {"consumed": self.consumed, "seed": self.seed}

    def load_state_dict(self, state: dict) -> None:
        self.consumed = int(state["consumed"])


def _one_thread(_worker_id: int) -> None:
    # workers are processes of their own: one intra-op thread each avoids oversubscribing the cores
    torch.set_num_threads(1)
