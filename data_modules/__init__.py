"""LightningDataModules for esm_lit episodes and real data."""
from data_modules.episode_windows import EpisodeWindowDataModule
from data_modules.long_episodes import LongEpisodeDataModule
from data_modules.triplets import TripletDataModule

__all__ = ["EpisodeWindowDataModule", "LongEpisodeDataModule", "TripletDataModule"]
