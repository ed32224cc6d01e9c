"""How good are the Place Unit's loop closures and the view registration on one long episode?

    python scripts/analysis/check_loop_closure_registration.py ROOT BVU_CKPT PU_CKPT [--split test] [--episode 0]
        [--alpha 0.9] [--gt-views]

Runs HDU + BVU + GU + PU (no correction) over the episode with the measured egomotion and prints:
* the dead-reckoning error (position m, heading deg) at t = 448 and 1,580;
* the loop closures at ``alpha`` and the share whose recalled frame is truly within 1 m;
* for those matches, the median error of the relative pose (t in the frame of a) from the HDU and after
  ``ViewRegistration`` (default settings) of the per-frame maps, and the share of registrations off by more than
  0.5 m or 8 deg. ``--gt-views`` registers the GT per-frame maps instead of the BVU's.
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

from data_modules.long_episodes import LongEpisodeDataModule
from esm_lit.evaluation.fig6 import place_unit
from esm_lit.geometry import relative, wrap_angle
from esm_lit.models.view_registration import ViewRegistration
from esm_lit.checkpoints import bvu_and_settings_from_checkpoint
from esm_lit.runtime.parts import build_core


def _err(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    e = relative(a, b)
    return float(np.hypot(e[0], e[1])), float(abs(np.degrees(wrap_angle(e[2]))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root"), ap.add_argument("bvu_ckpt"), ap.add_argument("pu_ckpt")
    ap.add_argument("--split", default="test"), ap.add_argument("--episode", type=int, default=0)
    ap.add_argument("--alpha", type=float, default=0.9), ap.add_argument("--gt-views", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    (bvu, h), pu = bvu_and_settings_from_checkpoint(a.bvu_ckpt), place_unit(a.pu_ckpt)
    dm = LongEpisodeDataModule(root=a.root, split=a.split, image_size=int(h["image_size"]))
    dm.setup("test")
    b = list(dm.test_dataloader())[a.episode]
    core = build_core({"bvu": bvu, "place_net": pu.net, "corrector": None},
                      dict(memory="world", memory_size=200, map_extent=bvu.map_extent, map_size=bvu.map_size,
                           store_embeddings=False, distance=pu.distance, alpha=a.alpha))
    true = b["pose"][0].double().numpy()
    core.reset(true[0])
    meas = []
    with torch.no_grad():
        for t in range(true.shape[0]):
            core.step(b["frames"][:, t], b["delta_measured"][:, t])
            meas.append(core.pose.copy())
        views = b["local_map"][0] if a.gt_views else bvu.predict_single(b["frames"][0])
    meas = np.asarray(meas)
    for t in (448, 1580):
        if t <= len(meas):
            print(f"dead reckoning at t={t}: %.2f m, %.1f deg" % _err(true[t - 1], meas[t - 1]))
    m = core.matches
    if not m:
        print("no loop closures")
        return
    dist = np.array([np.hypot(*(true[x.step, :2] - true[x.match, :2])) for x in m])
    print(f"loop closures at alpha={a.alpha}: {len(m)}, truly within 1 m: {(dist < 1).mean():.1%}")
    reg, rows = ViewRegistration(bvu.map_extent), []
    for x, d in zip(m, dist):
        if d >= 1:
            continue
        truth, hdu = relative(true[x.match], true[x.step]), relative(meas[x.match], meas[x.step])
        r = reg(views[x.match].float(), views[x.step].float(), hdu)
        rows.append((*_err(truth, hdu), *_err(truth, r.rel)))
    e = np.asarray(rows)
    print(f"true matches: {len(e)}; median relative-pose error HDU %.2f m / %.1f deg, registered %.2f m / %.1f deg"
          % tuple(np.median(e, axis=0)))
    print(f"registrations off by > 0.5 m or > 8 deg: {((e[:, 2] > 0.5) | (e[:, 3] > 8)).mean():.1%}")


if __name__ == "__main__":
    main()
