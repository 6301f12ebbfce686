"""The paper's Fig. 3 with this planner: nominal LIPM gait for several T_nom -> docs/fig3_lipm_nominal.png.

CoM height 0.3 m, 0.1 m/s forward, step width 0.1 m; the planner drives a
point-foot LIPM with instantaneous steps (bruce_planner.lipm)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bruce_common.params import load_node_params  # noqa: E402
from bruce_planner.config import NODE_NAME, PLANNER_PARAMS  # noqa: E402
from bruce_planner.lipm import LipmWalker  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "fig3_lipm_nominal.png"


def main() -> None:
    fig, ax = plt.subplots(figsize=(8, 4))
    for t_nom in (0.18, 0.22, 0.30, 0.40):
        p = load_node_params(NODE_NAME, PLANNER_PARAMS, None,
                             {"t_nom": t_nom, "t_min": 0.8 * t_nom, "t_max": 1.4 * t_nom, "step_width": 0.1})
        walker = LipmWalker(p, 0.30)
        walker.start_on_nominal((0.1, 0.0, 0.0))
        cx, cy, dx, dy = [], [], [], []
        while walker.t < 3.0:
            walker.step()
            cx.append(walker.c[0])
            cy.append(walker.c[1])
            dx.append(walker.dcm[0])
            dy.append(walker.dcm[1])
        line, = ax.plot(cx, cy, label=f"CoM, T_nom = {t_nom:.2f} s")
        ax.plot(dx, dy, "--", color=line.get_color(), alpha=0.5, linewidth=0.8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Nominal LIPM gait (dashed: DCM), c_z 0.3 m, 0.1 m/s, width 0.1 m")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
