// The railway bench's workload on BeamDyn (github.com/addeKTH/BeamDyn, KTH: a public,
// single-threaded JavaScript code for moving loads on beams), for `vbisweep bench --case
// railway` to be compared with on the same machine:
//   node sweeps/bench/beamdyn-hslm.js /path/to/BeamDyn [repeats]
// The ten HSLM-A trains at 101 speeds from 140 to 420 km/h over the 2 × 20 m continuous
// beam of sweeps/bench/bench-railway.toml (EI 5e10 N·m², 15 t/m, 1 % damping, 1 m elements,
// the modes up to 30 Hz: three, to 28.7 Hz), at BeamDyn's own defaults (20 samples a period
// of the highest mode, its free vibration, the static correction and the section forces).
// Prints the model's frequencies, the time of the dynamic runs (best of `repeats`) and
// each train's peak deflection and deck acceleration over the speeds.
'use strict';
const path = require('path');
const dir = process.argv[2];
if (!dir) {
    console.error('usage: node beamdyn-hslm.js BEAMDYN_DIR [repeats]');
    process.exit(2);
}
const repeats = Number(process.argv[3] || 3);
const BD = require(path.resolve(dir, 'beamdyn2d.js'));
const TL = require(path.resolve(dir, 'trainloads.js'));

const v = [];
for (let k = 0; k <= 100; k++) v.push(140 + 2.8 * k);
const inp = {
    L: [20, 20], m: 15e3, EI: 5e10, xi: 1.0, dL: 1, bc: [[0, 1], [20, 1], [40, 1]],
    v, W: 0, Nmod: 3, fmax: 30, statCorr: true, secForces: process.env.SECTION_FORCES !== "0",
    F_train: TL.buildTrains('HSLM-A', 20),
};
const model = BD.buildModel(inp);
console.log('frequencies (Hz):', Array.from(model.f).map(f => f.toFixed(3)).join(' '),
    ' fs:', model.fs, 'Hz  t_fr:', model.t_fr, 's');
let best = Infinity, results = null;
for (let r = 0; r < repeats; r++) {
    const t0 = process.hrtime.bigint();
    const out = inp.F_train.map(tr => BD.runTrain(model, inp, tr, inp.v, inp.v));
    const s = Number(process.hrtime.bigint() - t0) / 1e9;
    if (s < best) { best = s; results = out; }
}
console.log(`dynamic runs: ${inp.F_train.length} trains x ${v.length} speeds in ${best.toFixed(3)} s (best of ${repeats})`);
results.forEach((r, k) => {
    const d = Math.max(...r.dmax), a = Math.max(...r.amax);
    console.log(`HSLM-A${k + 1}  max deflection ${d.toExponential(5)} m  max deck acceleration ${a.toExponential(5)} m/s2`);
});
