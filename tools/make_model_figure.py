"""Draw the README's model figure: HYDROïD in single support and a zoom on the rolling knee.

    .venv/bin/python tools/make_model_figure.py [--out docs/model.png]

Every point comes from Pinocchio frame placements of the generated URDF (not from the closed-form
kinematics), so the figure also shows that the URDF is the paper's geometry (eq. 1-6).
"""

from __future__ import annotations

# isort: off
import rollingknee  # noqa: F401  (before numpy: it pins the CPU kernels, rollingknee.cpu_kernels)

# isort: on
import argparse
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from rollingknee import Biped, load_robot
from rollingknee.dynamics.kinematics import pinocchio_state, theta_from_task
from rollingknee.io import atomic_write_bytes


def _xz(data, biped, frame):
    t = data.oMf[biped.frame_id(frame)].translation
    return np.array([t[0], t[2]])


def draw(out: Path) -> Path:
    params = load_robot().with_radii(0.06, 0.04)  # unequal radii, so that r1 and r2 show
    biped = Biped.from_params(params)
    hp = params.foot.ankle_height_m
    task = np.array([0.06, hp + 0.64, 0.05, 0.30, hp + 0.06, 0.25])
    theta = theta_from_task(biped, task)
    q, _, _ = pinocchio_state(biped, "right", theta[None], np.zeros((1, 6)), np.zeros((1, 6)))
    data = biped.data()
    pin.framesForwardKinematics(biped.model, data, q[0])

    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(11, 6.5), width_ratios=[1.25, 1])
    colors = {"right": "tab:blue", "left": "tab:orange"}
    for side, label in (("right", "stance leg"), ("left", "swing leg")):
        c = colors[side]
        H = _xz(data, biped, f"{side}_femur")
        C2 = _xz(data, biped, f"{side}_rod")
        C1 = _xz(data, biped, f"{side}_tibia")
        A = _xz(data, biped, f"{side}_foot")
        heel, toe = _xz(data, biped, f"{side}_heel"), _xz(data, biped, f"{side}_toe")
        for a in (ax, zoom):
            a.plot(*np.array([H, C2]).T, "-", color=c, lw=4, label=label if a is ax else None)
            a.plot(*np.array([C2, C1]).T, "-", color="k", lw=1.5)
            a.plot(*np.array([C1, A]).T, "-", color=c, lw=4, alpha=0.6)
            a.plot(*np.array([A, heel, toe, A]).T, "-", color=c, lw=2)
            a.add_patch(plt.Circle(C2, params.r2_m, fill=False, color=c, lw=1.5))
            a.add_patch(plt.Circle(C1, params.r1_m, fill=False, color=c, lw=1.5, ls="--"))
        K = C1 + params.r1_m * (C2 - C1) / np.linalg.norm(C2 - C1)
        if side == "right":
            for name, p, dx in (("H", H, 0.02), ("C2", C2, 0.02), ("C1", C1, 0.02),
                                ("A1", A, 0.02), ("K1", K, -0.045)):
                zoom.annotate(name, p, (p[0] + dx, p[1] + 0.005), fontsize=11)
                zoom.plot(*p, "ko", ms=4)
            zoom.annotate("", C2 + params.r2_m * np.array([0.7071, 0.7071]), C2,
                          arrowprops={"arrowstyle": "->"})
            zoom.text(*(C2 + np.array([0.012, 0.032])), "r2", fontsize=11)
            zoom.annotate("", C1 + params.r1_m * np.array([0.7071, -0.7071]), C1,
                          arrowprops={"arrowstyle": "->"})
            zoom.text(*(C1 + np.array([0.03, -0.03])), "r1", fontsize=11)
            ax.text(*(0.5 * (H + C2) + [0.03, 0]), "l2' = l2 - r2", fontsize=9)
            ax.text(*(0.5 * (C1 + A) + [0.03, 0]), "l1' = l1 - r1", fontsize=9)
            zoom.set_xlim(K[0] - 0.16, K[0] + 0.16)
            zoom.set_ylim(K[1] - 0.16, K[1] + 0.16)
    Hp = _xz(data, biped, "trunk")
    N = Hp + params.trunk_length_m * np.array([np.sin(-q[0, 2]), np.cos(q[0, 2])])
    ax.plot(*np.array([Hp, N]).T, "-", color="tab:green", lw=6, label="trunk (l3)")
    ax.plot([-0.3, 0.5], [0, 0], "k-", lw=1)
    ax.plot(0, 0, "k^", ms=9)
    ax.text(0.01, -0.05, "O0 (world origin: stance ankle projection)", fontsize=9)
    ax.annotate("", (0.15, 0.0), (0.0, 0.0), arrowprops={"arrowstyle": "->", "color": "r"})
    ax.annotate("", (0.0, 0.15), (0.0, 0.0), arrowprops={"arrowstyle": "->", "color": "r"})
    ax.text(0.16, -0.01, "x", color="r")
    ax.text(-0.02, 0.16, "z", color="r")
    ax.set_aspect("equal")
    ax.set_title("HYDROïD, single support (points from Pinocchio frames)")
    ax.legend(loc="upper right", fontsize=9)
    ax.grid(alpha=0.3)
    zoom.set_aspect("equal")
    zoom.set_title("Rolling knee: femur circle r2 (C2) on tibia circle r1 (C1)\n"
                   "γ = (r1 q_tibia + r2 q_femur)/(r1 + r2); actuated joint at C2")
    zoom.grid(alpha=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(out, buf.getvalue())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" /
                                         "model.png"))
    print(f"wrote {draw(Path(ap.parse_args(argv).out))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
