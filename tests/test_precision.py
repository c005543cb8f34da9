"""The precision a run trains at when its config leaves it unset: bf16 autocast only on bf16 hardware."""

from __future__ import annotations

import math

import pytest

from gripper_cvae.precision import cpu_bf16_flags, fastest_precision

# /proc/cpuinfo as Linux writes it: the flags line of each core; of the machines this project met
XEON_AVX512 = "processor\t: 0\nmodel name\t: Intel(R) Xeon(R) CPU @ 2.00GHz\nflags\t\t: fpu sse avx2 avx512f avx512bw\n"
SAPPHIRE_RAPIDS = "processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512_bf16 amx_bf16 amx_tile\n"
ZEN4 = "processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512_bf16\n"
AMD_AVX2 = "processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse avx2\n"


@pytest.mark.parametrize("cpuinfo, flags, chosen", [
    (XEON_AVX512, [], "32-true"), (AMD_AVX2, [], "32-true"), ("", [], "32-true"),
    (SAPPHIRE_RAPIDS, ["avx512_bf16", "amx_bf16"], "bf16-mixed"), (ZEN4, ["avx512_bf16"], "bf16-mixed"),
    # a flag's name elsewhere (the model name, another flag's prefix) is not the flag
    ("model name\t: avx512_bf16 edition\nflags\t\t: fpu avx512_bf16x\n", [], "32-true"),
])
def test_a_cpu_trains_in_bf16_only_with_bf16_units(cpuinfo, flags, chosen):
    assert cpu_bf16_flags(cpuinfo) == flags
    precision, why = fastest_precision("cpu", cpuinfo=cpuinfo)
    assert precision == chosen
    assert ("has bf16 units" in why) == (chosen == "bf16-mixed") and ("no bf16 units" in why) == (chosen == "32-true")


def test_the_cpu_rule_holds_for_auto_without_a_gpu_and_other_accelerators_get_float32(monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert fastest_precision("auto", cpuinfo=SAPPHIRE_RAPIDS)[0] == "bf16-mixed"
    assert fastest_precision(None, cpuinfo=XEON_AVX512)[0] == "32-true"
    assert fastest_precision("mps", cpuinfo=SAPPHIRE_RAPIDS) == (
        "32-true", "accelerator mps: float32, the precision every device supports")
    assert fastest_precision("gpu", cpuinfo=SAPPHIRE_RAPIDS) == ("32-true", "this GPU has no bf16 arithmetic")


def test_a_bf16_training_step_runs_on_this_cpu_whichever_precision_is_its_default(pincer):
    """bf16 autocast, the default on bf16 hardware, trained for real here too (emulated where the CPU
    has no bf16 units): the network computes in bf16, the weights stay float32 and move, the loss is
    finite. The default's own precision is trained by tests/cli/test_cli.py and tests/test_learning.py."""
    import lightning as L
    import torch

    from gripper_cvae.data.datamodule import GripperDataModule
    from gripper_cvae.model.cvae import GripperCVAE
    from tests.helpers import TINY

    L.seed_everything(0)
    model = GripperCVAE(str(pincer), **TINY)
    data = GripperDataModule(str(pincer), num_points=64, batch_size=32, batches_per_epoch=4, val_size=64)
    before = {k: v.clone() for k, v in model.state_dict().items() if v.is_floating_point()}
    dtypes = []
    first_linear = next(m for m in model.modules() if isinstance(m, torch.nn.Linear))
    first_linear.register_forward_hook(lambda _m, _i, out: dtypes.append(out.dtype) if model.training else None)
    losses = []

    class Losses(L.Callback):
        def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
            losses.append(float(outputs["loss"]))

    trainer = L.Trainer(max_steps=4, precision="bf16-mixed", accelerator="cpu", logger=False, callbacks=[Losses()],
                        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                        limit_val_batches=0)
    trainer.fit(model, data)
    assert trainer.global_step == 4 and len(losses) == 4 and all(math.isfinite(x) for x in losses)
    assert dtypes and set(dtypes) == {torch.bfloat16}  # autocast ran the layers in bf16
    after = model.state_dict()
    assert all(after[k].dtype == torch.float32 and torch.isfinite(after[k]).all() for k in before)
    assert any(not torch.equal(after[k], v) for k, v in before.items())  # the optimiser moved the weights
