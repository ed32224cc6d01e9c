"""esm_lit.checkpoints: the one public way to read a checkpoint.

* ``load_weights_only`` / ``verify_checkpoint`` (``safe_load``): ``torch.load(weights_only=True)`` whatever the
  environment says; a refused or corrupt file is a ``CheckpointError`` naming it;
* ``read_checkpoint``, ``read_hparams``, ``load_prefixed`` (``weights``): a checkpoint's dict, its hyperparameters,
  a sub-network's weights by state-dict prefix with strict key checks;
* ``bvu_settings`` / ``pu_settings`` / ``corrector_settings`` / ``esmn_settings``, ``resolve_settings``,
  ``same_setting`` (``weights``): the settings a checkpoint was trained with, and checking given settings
  against them;
* ``bvu_from_checkpoint`` (``bvu_and_settings_from_checkpoint``), ``place_net_from_checkpoint``, ``corrector_from_checkpoint``,
  ``esmn_parts_from_checkpoint``, ``system_from_checkpoint`` (``modules``): modules rebuilt from a file, read once.
"""
from esm_lit.checkpoints.modules import (bvu_and_settings_from_checkpoint, bvu_from_checkpoint,
                                         corrector_from_checkpoint, esmn_parts_from_checkpoint,
                                         place_net_from_checkpoint, system_from_checkpoint)
from esm_lit.checkpoints.safe_load import CheckpointError, load_weights_only, verify_checkpoint
from esm_lit.checkpoints.weights import (bvu_settings, corrector_settings, esmn_settings, load_prefixed,
                                         pu_settings, read_checkpoint, read_hparams, read_state_dict,
                                         resolve_settings, same_setting)

__all__ = ["bvu_and_settings_from_checkpoint", "bvu_from_checkpoint", "corrector_from_checkpoint", "esmn_parts_from_checkpoint",
           "place_net_from_checkpoint", "system_from_checkpoint", "CheckpointError", "load_weights_only",
           "verify_checkpoint", "bvu_settings", "corrector_settings", "esmn_settings", "load_prefixed",
           "pu_settings", "read_checkpoint", "read_hparams", "read_state_dict", "resolve_settings", "same_setting"]
