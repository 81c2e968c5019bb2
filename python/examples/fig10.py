"""The paper's Fig. 10 from Python: the first mid-span's DAF against the speed ratio, one
curve per mass ratio (`python fig10.py --plot` draws it with matplotlib)."""
import sys
from pathlib import Path

import vbisweep

root = Path(__file__).resolve().parents[2]
result = vbisweep.load(root / "sweeps/paper/fig10-speed.toml").run(backend="cpu", progress=False)
curves = result.table.pivot(on="mass_ratio", index="speed_ratio", values="daf_1").sort("speed_ratio")
print(curves)
peak = result.table.sort("daf_1", descending=True).row(0, named=True)
print(f"largest DAF {peak['daf_1']:.4f} at speed ratio {peak['speed_ratio']:.4f}, mass ratio {peak['mass_ratio']}")
if "--plot" in sys.argv:
    import matplotlib.pyplot as plt
    for m in curves.columns[1:]:
        plt.plot(curves["speed_ratio"], curves[m], label=f"mass ratio {m}")
    plt.xlabel("speed ratio v / v_cr"), plt.ylabel("DAF, span 1"), plt.legend()
    plt.savefig("fig10.png", dpi=150)
