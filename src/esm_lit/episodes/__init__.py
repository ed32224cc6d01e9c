"""The on-disk episode format: write, read, verify, validate, manifest."""
from esm_lit.episodes.format import (ARRAY_SPECS, FORMAT_VERSION, Episode, EpisodeError, is_complete, read_episode,
                                     read_meta, remove_stale, validate_arrays, verify_episode, write_episode)
from esm_lit.episodes.manifest import episode_dirs, read_manifest, write_manifest

__all__ = ["ARRAY_SPECS", "FORMAT_VERSION", "Episode", "EpisodeError", "is_complete", "read_episode", "read_meta",
           "remove_stale", "validate_arrays", "verify_episode", "write_episode", "episode_dirs", "read_manifest",
           "write_manifest"]
