"""The streaming frame conversion equals the DataModules' one; inference never imports Lightning."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

from data_modules._common import frames_to_tensor
from esm_lit.runtime.preprocess import frames_to_network, network_to_uint8


@pytest.mark.parametrize("size", [48, 64, 80])
def test_same_tensors_as_the_data_modules(size):
    frames = np.random.default_rng(0).integers(0, 256, size=(3, size, size + 16, 3), dtype=np.uint8)
    assert torch.equal(frames_to_network(frames, 64), frames_to_tensor(frames, 64))
    assert torch.equal(frames_to_network(frames[1], 64), frames_to_tensor(frames[1:2], 64)[0])


def test_round_trip_and_bad_input():
    frames = np.random.default_rng(1).integers(0, 256, size=(2, 32, 32, 3), dtype=np.uint8)
    np.testing.assert_array_equal(network_to_uint8(frames_to_network(frames, 32)), frames)
    with pytest.raises(ValueError, match="uint8"):
        frames_to_network(frames.astype(np.float32), 32)


def test_streaming_does_not_import_lightning():
    code = "import sys, esm_lit.streaming; print('lightning' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
