"""One headless ViZDoom game on one level: frames (RGB24) with the depth buffer, the level's sectors and lines,
the player's pose, teleporting (console ``warp``, whole map units) and exact turns (``TURN_LEFT_RIGHT_DELTA``).

The engine's config file and node cache go to ``engine_cache_dir()``, not the working directory.
Settings: ``-nomonsters`` (no monsters), ``god`` (nukage and crushers cannot end an episode), ``sv_cheats 1``
(``warp``), no HUD, weapon, crosshair, particles, effect sprites, screen flashes or messages; items stay where the
level puts them (they never move). Positions are Doom map units, angles degrees CCW from +x
(``geometry.doom_to_world_pose`` converts). ``TURN_LEFT_RIGHT_DELTA`` = +v turns clockwise by v degrees.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from esm_lit.doom.wad import BASE_IWAD, LevelRef, vizdoom_dir

#: The engine's horizontal field of view (degrees) at 4:3 screen sizes (its default fov 90).
HFOV_DEG = 90.0
#: Tics run after a new episode before turns take effect (the engine ignores input in the first few tics).
SETTLE_TICS = 12


@dataclass(frozen=True)
class Line:
    """A linedef (map units): ends, and the engine's blocking flag (ML_BLOCKING / BLOCKEVERYTHING / BLOCK_PLAYERS)."""

    x1: float
    y1: float
    x2: float
    y2: float
    blocking: bool


@dataclass(frozen=True)
class Sector:
    """A sector: floor and ceiling heights (map units) and its lines."""

    floor: float
    ceiling: float
    lines: tuple[Line, ...]


def engine_cache_dir() -> Path:
    """Where the engine writes its config (_vizdoom.ini) and node cache: $XDG_CACHE_HOME/esm_lit/vizdoom (or
    ~/.cache/...), never the working directory."""
    d = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "esm_lit" / "vizdoom"
    d.mkdir(parents=True, exist_ok=True)
    return d


class DoomSession:
    """A running game on ``ref`` with a ``width`` x ``height`` screen (one of ViZDoom's resolutions)."""

    def __init__(self, ref: LevelRef, width: int = 160, height: int = 120) -> None:
        self.ref, self.width, self.height = ref, width, height
        probe = self._game(sectors=True)     # the level's geometry, read once: copying it costs every step
        self._sectors = _read_sectors(probe.get_state())
        probe.close()
        self.game = self._game(sectors=False)
        self.restart()

    def _game(self, sectors: bool):
        import vizdoom as vzd

        ref, g = self.ref, vzd.DoomGame()
        if ref.iwad:
            g.set_doom_game_path(str(ref.wad))
        else:
            g.set_doom_game_path(str(vizdoom_dir() / BASE_IWAD))
            g.set_doom_scenario_path(str(ref.wad))
        g.set_doom_map(ref.level)
        try:
            g.set_screen_resolution(getattr(vzd.ScreenResolution, f"RES_{self.width}X{self.height}"))
        except AttributeError:
            raise ValueError(f"dataset.doom.render_size: {self.width}x{self.height} is not a ViZDoom screen "
                             f"resolution") from None
        g.set_screen_format(vzd.ScreenFormat.RGB24)
        g.set_window_visible(False)
        g.set_depth_buffer_enabled(True)
        g.set_sectors_info_enabled(sectors)
        for setter in ("set_render_hud", "set_render_weapon", "set_render_crosshair", "set_render_particles",
                       "set_render_effects_sprites", "set_render_messages", "set_render_screen_flashes",
                       "set_render_corpses", "set_render_decals"):
            getattr(g, setter)(False)
        g.set_available_buttons([vzd.Button.TURN_LEFT_RIGHT_DELTA])
        g.set_available_game_variables([vzd.GameVariable.POSITION_X, vzd.GameVariable.POSITION_Y,
                                        vzd.GameVariable.ANGLE, vzd.GameVariable.POSITION_Z])
        g.add_game_args("-nomonsters +sv_cheats 1")
        g.set_episode_timeout(0)
        g.set_mode(vzd.Mode.PLAYER)
        cache = engine_cache_dir()
        g.set_doom_config_path(str(cache / "_vizdoom.ini"))
        old = os.getcwd()
        os.chdir(cache)                      # the engine process keeps this folder for its node cache (_vizdoom/)
        try:
            g.init()
        finally:
            os.chdir(old)
        return g

    def restart(self) -> None:
        """New episode at the level's player start; god mode; let the start-up tics pass."""
        self.game.new_episode()
        self.game.send_game_command("god")
        for _ in range(SETTLE_TICS):
            self.game.make_action([0.0], 1)
        self._last = None

    def pose_units(self) -> np.ndarray:
        """(x, y, angle_deg, z) of the player now (map units, degrees; z = the height of its feet)."""
        return np.asarray(self.game.get_state().game_variables[:4], np.float64)

    def sectors(self) -> list[Sector]:
        """Every sector of the level as the engine has it at the start."""
        return list(self._sectors)

    def step_to(self, x: int, y: int, angle_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Teleport to map point (x, y) (whole units) and turn to ``angle_deg`` in one tic. Returns
        (pose (x, y, angle_deg, z) the engine reports, rgb (H, W, 3) uint8, depth (H, W) uint8)."""
        cur = self._last[2] if self._last is not None else self.pose_units()[2]
        turn = (angle_deg - cur + 180.0) % 360.0 - 180.0
        self.game.send_game_command(f"warp {int(x)} {int(y)}")
        self.game.make_action([-turn], 1)
        st = self.game.get_state()
        pose = np.asarray(st.game_variables[:4], np.float64)
        self._last = pose
        return pose, st.screen_buffer, st.depth_buffer

    def close(self) -> None:
        """End the game."""
        self.game.close()


def _read_sectors(state) -> list[Sector]:
    out = []
    for s in state.sectors:
        lines = tuple(Line(float(li.x1), float(li.y1), float(li.x2), float(li.y2), bool(li.is_blocking))
                      for li in s.lines)
        out.append(Sector(float(s.floor_height), float(s.ceiling_height), lines))
    return out
