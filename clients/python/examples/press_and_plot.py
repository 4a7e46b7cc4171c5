"""Drive the tool into the vessel wall and plot the force it feels.

Start a server (`cargo run --release`), then:

    python clients/python/examples/press_and_plot.py --out force.png

The tool starts on the lumen's axis, moves 0.5 mm into the wall at +x over
two seconds, holds, and comes back; every contact sample's force is
plotted against time.
"""

import argparse

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import vesselsim  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--server", default="tcp://127.0.0.1:7878")
    ap.add_argument("--out", default="force.png")
    ap.add_argument("--token", default=None)
    args = ap.parse_args()

    times, forces = [], []
    with vesselsim.connect(args.server, role="master", name="press_and_plot", token=args.token) as c:
        c.subscribe(contact=True)
        # 0 → 2.5 mm (the wall is at 3 mm, the sphere's radius 1 mm) and back.
        path = np.concatenate([np.linspace(0.0, 0.0025, 60), np.full(30, 0.0025), np.linspace(0.0025, 0.0, 60)])
        for x in path:
            c.servo_cp([x, 0.0, 0.015])
            # About 20 steps at 1 kHz per pose: read what came meanwhile.
            for _ in range(20):
                s = c.wait_contact(timeout_s=0.5)
                if s is None:
                    break
                times.append(s.sim_time_s)
                forces.append(s.force_n.copy())
        for _, code, message in c.errors():
            print(f"refused: {code}: {message}")
    forces = np.array(forces)
    t = np.array(times) - times[0]
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, name in enumerate("xyz"):
        ax.plot(t, forces[:, k], label=f"F{name}")
    ax.plot(t, np.linalg.norm(forces, axis=1), "k", lw=2, label="|F|")
    ax.set_xlabel("sim time (s)")
    ax.set_ylabel("force on the tool (N)")
    ax.set_title("Tool pressed 0.5 mm into the vessel wall and released")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"{len(t)} samples, peak {np.linalg.norm(forces, axis=1).max():.4f} N, plot in {args.out}")


if __name__ == "__main__":
    main()
