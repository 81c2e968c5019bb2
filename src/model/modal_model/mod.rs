//! The modal model: what every structure model produces and every stepper consumes.
//!
//! A modal model is shared, read-only data (the *Model* of the Model/Data split): natural
//! circular frequencies ω_i (ascending), modal damping ratios, the support positions, the
//! rail lines, the structure's total mass, and mass-normalised mode shapes φ_i(x, rail).
//! Structure models (the analytic simply supported beam, the FE beam, the FE plate with rails,
//! imported modes) only have to fill a [`ModalModel`]; the steppers never see which one it was.

pub mod cholesky;
pub mod eigen;
pub mod fe_beam;
pub mod fe_plate;
pub mod hermite;
pub mod modes_file;
pub mod simply_supported;
pub mod sparse;

pub(crate) use crate::lanes::{blend, lanewise};
pub use fe_beam::{FeBeam, FeError, Restraint, Support};
pub use fe_plate::{FePlate, Longitudinal, PlateSection, RailSection};
pub use hermite::{HermiteShapes, InfluenceColumns, LaneElements};
pub use simply_supported::SimplySupportedBeam;

/// Evaluates every mode shape (and its slope dφ/dx) at one point of one rail line.
///
/// Implementations must return 0 outside the structure (x < 0 or x > length): the track
/// there is the rigid approach or exit ramp. The steppers are generic over this trait, so
/// the choice of shape representation is made once per run, not inside the time loop.
pub trait ShapeEval: Sync {
    /// Fill `phi[i] = φ_i(x, rail)` and, when `SLOPES`, `dphi[i] = dφ_i/dx (x, rail)` for
    /// every mode i (the slopes are only needed with contact dampers).
    fn eval<const SLOPES: bool>(&self, x: f64, rail: usize, phi: &mut [f64], dphi: &mut [f64]);

    /// As `eval`, and `residual[j]` = R_j(x) = IL_j(x) − Σ_i EI φ″_i(s_j) φ_i(x) / ω_i²: the
    /// exact static influence line of mid-span j's sagging moment (per unit downward force
    /// at x) less the retained modes' share of it — the quasi-static moment of the modes
    /// left out, which the moments' static correction adds (beam models, one entry per
    /// mid-span; `residual` is empty for the others).
    fn eval_residual<const SLOPES: bool>(
        &self,
        x: f64,
        rail: usize,
        phi: &mut [f64],
        dphi: &mut [f64],
        residual: &mut [f64],
    );

    /// `eval_residual` at W points at once (one per lane of the lockstep engine), in
    /// structure-of-arrays form: `phi[i][l]` is mode i at lane l's `x[l]`, and likewise
    /// `dphi` and `residual`. Each lane gets exactly what `eval_residual` gives at its x (the
    /// same operations in the same order), so that the two engines agree bit for bit. The
    /// points move little from call to call (a contact, an axle slot): `cache` keeps each
    /// lane's element and its table rows from the last call, so that tabulated shapes load
    /// a lane's rows only when its point changes element; analytic shapes ignore it.
    /// `simd`: the instruction set the caller runs under (see `lanewise`).
    #[allow(clippy::too_many_arguments)]
    fn eval_residual_lanes<const SLOPES: bool, const W: usize, V: pulp::Simd>(
        &self,
        simd: V,
        x: &[f64; W],
        rail: usize,
        cache: &mut LaneElements<W>,
        phi: &mut [[f64; W]],
        dphi: &mut [[f64; W]],
        residual: &mut [[f64; W]],
    );
}

/// Lane l of `value` where `inside[l]`, else 0 (a point off the structure).
#[inline(always)]
pub(crate) fn inside_or_zero<const W: usize>(inside: &[bool; W], value: [f64; W]) -> [f64; W] {
    blend(inside, value, [0.0; W])
}

/// The mode-shape representations a modal model may carry.
#[derive(Debug, Clone)]
pub enum ModeShapes {
    /// φ_i(x) = amplitude · sin(iπx/length), i = 1..n (simply supported beam).
    Sine(SineShapes),
    /// Cubic Hermite interpolation of nodal values and slopes along each rail line: the
    /// exact field of Hermite beam elements, and the form imported modes take.
    Hermite(HermiteShapes),
}

/// Analytic shapes of a simply supported uniform span.
#[derive(Debug, Clone)]
pub struct SineShapes {
    pub length: f64,
    /// sqrt(2 / (m L)): the mass-normalising amplitude.
    pub amplitude: f64,
    pub modes: usize,
    /// The modes' share of each tracked influence line, line-major (`modes` each): first
    /// the mid-span moment's, c_i = −EI φ″_i(L/2) / ω_i², then those of `lines`
    /// (`ModalModel::refresh_moment_residuals`).
    pub residual_rows: Vec<f64>,
    /// The load effects tracked beside the mid-span moment (`ModalModel::track_load_effects`):
    /// each a straight line a + b x with its kink and jump at its section.
    pub lines: Vec<SineLine>,
}

/// A simple span's influence line IL(x) = a + b x + κ|x − s| + σ sgn(x − s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineLine {
    pub a: f64,
    pub b: f64,
    pub section: f64,
    pub kink: f64,
    pub step: f64,
}

impl SineLine {
    /// IL(x) − S(x): the kink and the jump at the section.
    #[inline(always)]
    fn singular(&self, x: f64) -> f64 {
        let d = x - self.section;
        self.kink * d.abs() + self.step * hermite::sgn(d)
    }
}

impl ShapeEval for SineShapes {
    #[inline]
    fn eval<const SLOPES: bool>(&self, x: f64, rail: usize, phi: &mut [f64], dphi: &mut [f64]) {
        self.eval_residual::<SLOPES>(x, rail, phi, dphi, &mut []);
    }

    #[inline]
    fn eval_residual<const SLOPES: bool>(
        &self,
        x: f64,
        _rail: usize,
        phi: &mut [f64],
        dphi: &mut [f64],
        residual: &mut [f64],
    ) {
        let n = self.modes;
        let (phi, dphi) = (&mut phi[..n], &mut dphi[..n]);
        if !(0.0..=self.length).contains(&x) {
            phi.fill(0.0);
            dphi.fill(0.0);
            residual.fill(0.0);
            return;
        }
        // sin(iθ), cos(iθ) by the Chebyshev recurrence: one sin_cos per point instead of
        // one per mode (the stepper calls this once per contact per step).
        let k = std::f64::consts::PI / self.length;
        let (s1, c1) = (k * x).sin_cos();
        let two_c1 = 2.0 * c1;
        let (mut s_prev, mut c_prev) = (0.0, 1.0);
        let (mut s, mut c) = (s1, c1);
        for i in 0..n {
            let ki = k * (i + 1) as f64;
            phi[i] = self.amplitude * s;
            if SLOPES {
                dphi[i] = self.amplitude * ki * c;
            }
            let s_next = two_c1 * s - s_prev;
            let c_next = two_c1 * c - c_prev;
            s_prev = s;
            c_prev = c;
            s = s_next;
            c = c_next;
        }
        // The simple span's influence line of its mid-span moment, x/2 up to L/2 and
        // (L − x)/2 after, less the modes' share.
        if let Some(r) = residual.first_mut() {
            let modal: f64 = self
                .residual_rows
                .iter()
                .zip(phi.iter())
                .map(|(c, p)| c * p)
                .sum();
            *r = 0.5 * x.min(self.length - x) - modal;
        }
        for (k, (r, line)) in residual.iter_mut().skip(1).zip(&self.lines).enumerate() {
            let c = &self.residual_rows[(k + 1) * n..(k + 2) * n];
            let modal: f64 = c.iter().zip(phi.iter()).map(|(c, p)| c * p).sum();
            *r = (line.a + line.b * x + line.singular(x)) - modal;
        }
    }

    #[inline(always)]
    fn eval_residual_lanes<const SLOPES: bool, const W: usize, V: pulp::Simd>(
        &self,
        _simd: V,
        x: &[f64; W],
        _rail: usize,
        _cache: &mut LaneElements<W>,
        phi: &mut [[f64; W]],
        dphi: &mut [[f64; W]],
        residual: &mut [[f64; W]],
    ) {
        let n = self.modes;
        let mut inside = [false; W];
        let (mut s, mut c, mut two_c1) = ([0.0; W], [0.0; W], [0.0; W]);
        let k = std::f64::consts::PI / self.length;
        for l in 0..W {
            inside[l] = (0.0..=self.length).contains(&x[l]);
            (s[l], c[l]) = (k * x[l]).sin_cos();
            two_c1[l] = 2.0 * c[l];
        }
        // The Chebyshev recurrence of `eval_residual`, lane by lane.
        let (mut s_prev, mut c_prev) = ([0.0; W], [1.0; W]);
        for i in 0..n {
            let ki = k * (i + 1) as f64;
            let (mut p, mut d) = ([0.0; W], [0.0; W]);
            for l in 0..W {
                p[l] = self.amplitude * s[l];
                d[l] = self.amplitude * ki * c[l];
                let s_next = two_c1[l] * s[l] - s_prev[l];
                let c_next = two_c1[l] * c[l] - c_prev[l];
                s_prev[l] = s[l];
                c_prev[l] = c[l];
                s[l] = s_next;
                c[l] = c_next;
            }
            phi[i] = inside_or_zero(&inside, p);
            if SLOPES {
                dphi[i] = inside_or_zero(&inside, d);
            }
        }
        if let Some(r) = residual.first_mut() {
            let mut out = [0.0; W];
            for l in 0..W {
                let mut modal = -0.0;
                for (ci, p) in self.residual_rows.iter().zip(&phi[..n]) {
                    modal += ci * p[l];
                }
                out[l] = 0.5 * x[l].min(self.length - x[l]) - modal;
            }
            *r = inside_or_zero(&inside, out);
        }
        // The other lines, each lane as `eval_residual` forms it.
        for (k, (r, line)) in residual.iter_mut().skip(1).zip(&self.lines).enumerate() {
            let c = &self.residual_rows[(k + 1) * n..(k + 2) * n];
            let mut out = [0.0; W];
            for l in 0..W {
                let mut modal = -0.0;
                for (ci, p) in c.iter().zip(&phi[..n]) {
                    modal += ci * p[l];
                }
                out[l] = (line.a + line.b * x[l] + line.singular(x[l])) - modal;
            }
            *r = inside_or_zero(&inside, out);
        }
        for rest in residual.iter_mut().skip(1 + self.lines.len()) {
            *rest = inside_or_zero(&inside, *rest);
        }
    }
}

/// Plain data shared by every scenario of a sweep.
#[derive(Debug, Clone)]
pub struct ModalModel {
    /// Natural circular frequencies ω_i (rad/s), ascending.
    pub omega: Vec<f64>,
    /// Support positions x along the track (span boundaries), ascending, first 0, last `length`.
    pub supports: Vec<f64>,
    /// Length of the structure (m).
    pub length: f64,
    /// Lateral positions of the rail lines (m); one line for a beam model.
    pub rails: Vec<f64>,
    /// Total mass of the structure (kg), the reference of the mass-ratio axis.
    pub total_mass: f64,
    /// Short description of each mode's shape ("bending", "torsion", …).
    pub kinds: Vec<&'static str>,
    pub shapes: ModeShapes,
    /// Beam models: the bending stiffness and the exact static reference of the mid-span
    /// moments (None for the plate and imported modes: no moment output there).
    pub bending: Option<Bending>,
}

/// A bridge state's stiffness: every element's material modulus times `modulus`
/// (temperature), and times `damage.factor` over the region [x0, x1] of the damage (the
/// elements whose centre lies there). Springs, supports and masses are unchanged.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StiffnessFactor {
    pub modulus: f64,
    pub damage: Option<Damage>,
}

/// A stiffness reduction over a region of the deck.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Damage {
    pub x0: f64,
    pub x1: f64,
    pub factor: f64,
}

impl StiffnessFactor {
    /// The intact structure at its reference modulus.
    pub const NONE: StiffnessFactor = StiffnessFactor {
        modulus: 1.0,
        damage: None,
    };

    /// The factor on the stiffness of an element centred at `x`.
    pub fn at(&self, x: f64) -> f64 {
        match self.damage {
            Some(d) if x >= d.x0 && x <= d.x1 => self.modulus * d.factor,
            _ => self.modulus,
        }
    }
}

/// What a beam model knows about its bending moments and its other load effects.
#[derive(Debug, Clone, PartialEq)]
pub struct Bending {
    /// Per span, EI at its mid-span section (of the element to its left) (N·m²).
    pub ei: Vec<f64>,
    /// Per span j, the exact static sagging moment at mid-span j under a unit downward force
    /// there (N·m per N): L/4 for a simple span, from an FE static solve for the FE beam.
    pub unit_moment: Vec<f64>,
    /// The load effects beyond the mid-span moments that the model can track, each with its
    /// exact influence line: hogging moments over the interior supports, support reactions,
    /// shears at the supports (EN 1991-2's envelope). Tracked only when asked for
    /// (`ModalModel::track_load_effects`): every tracked line costs each contact each step.
    pub effects: Vec<LoadEffect>,
    /// The `effects` are tracked (their lines are among the shapes' influence lines).
    pub effects_tracked: bool,
}

/// A load effect of a beam with its exact static influence line IL(x) per unit downward
/// force at x, as the quantity whose maximum is wanted (a hogging moment as −M).
#[derive(Debug, Clone, PartialEq)]
pub struct LoadEffect {
    pub kind: LoadEffectKind,
    /// The section s: the support's position.
    pub section: f64,
    /// The line's kink κ and jump σ at s (`InfluenceColumns`).
    pub kink: f64,
    pub step: f64,
    /// c_i = ⟨IL, φ_i⟩ in the mass inner product, for every mode of the model: the modes'
    /// share of the line (IL = Σ c_i φ_i over all modes) and, times −ω_i², the effect of a
    /// unit q_i (the mode's inertia load, seen through the influence line).
    pub coefficient: Vec<f64>,
    /// S = IL − κ|x − s| − σ sgn(x − s).
    pub smooth: SmoothLine,
}

/// What a load effect is, in the words of a bridge check (supports and spans count from 1
/// in its name, from 0 here).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadEffectKind {
    /// The hogging moment over an interior support, −M (N·m).
    SupportMoment { support: usize },
    /// The hogging moment at a mid-span, −M (N·m): loads on other spans, and the reversal
    /// of the sagging moment in free vibration.
    MidSpanHogging { span: usize },
    /// The support's upward reaction (N).
    Reaction { support: usize },
    /// The shear in `span` at its end over `support` (N), positive as the reaction it
    /// carries there.
    Shear { support: usize, span: usize },
}

impl LoadEffectKind {
    pub fn name(&self) -> String {
        match *self {
            LoadEffectKind::SupportMoment { support } => {
                format!("moment over support {}", support + 1)
            }
            LoadEffectKind::MidSpanHogging { span } => {
                format!("hogging moment at mid-span {}", span + 1)
            }
            LoadEffectKind::Reaction { support } => format!("reaction at support {}", support + 1),
            LoadEffectKind::Shear { support, span } => {
                format!("shear in span {} at support {}", span + 1, support + 1)
            }
        }
    }

    /// A short column-name form: `moment_s2`, `reaction_s1`, `shear_1_s1`.
    pub fn key(&self) -> String {
        match *self {
            LoadEffectKind::SupportMoment { support } => format!("moment_s{}", support + 1),
            LoadEffectKind::MidSpanHogging { span } => format!("hogging_{}", span + 1),
            LoadEffectKind::Reaction { support } => format!("reaction_s{}", support + 1),
            LoadEffectKind::Shear { support, span } => {
                format!("shear_{}_s{}", span + 1, support + 1)
            }
        }
    }

    /// "moment", "reaction" or "shear".
    pub fn quantity(&self) -> &'static str {
        match self {
            LoadEffectKind::SupportMoment { .. } | LoadEffectKind::MidSpanHogging { .. } => {
                "moment"
            }
            LoadEffectKind::Reaction { .. } => "reaction",
            LoadEffectKind::Shear { .. } => "shear",
        }
    }
}

/// A load effect's smooth part S on the model's shapes.
#[derive(Debug, Clone, PartialEq)]
pub enum SmoothLine {
    /// On the FE beam's nodes (line 0): values and slopes.
    Nodes { value: Vec<f64>, slope: Vec<f64> },
    /// On a simple span: a + b x.
    Linear { a: f64, b: f64 },
}

impl ModalModel {
    pub fn modes(&self) -> usize {
        self.omega.len()
    }

    /// Span lengths from the support positions.
    pub fn spans(&self) -> Vec<f64> {
        self.supports.windows(2).map(|w| w[1] - w[0]).collect()
    }

    /// Mid-span positions, one per span.
    pub fn mid_spans(&self) -> Vec<f64> {
        self.supports
            .windows(2)
            .map(|w| 0.5 * (w[0] + w[1]))
            .collect()
    }

    /// First natural frequency f_1 (Hz).
    pub fn first_frequency_hz(&self) -> f64 {
        self.omega[0] / (2.0 * std::f64::consts::PI)
    }

    /// v_cr = 2 · l_1 · f_1: the speed at which a constant force crosses the
    /// first span in half a period of the first mode.
    pub fn critical_speed(&self) -> f64 {
        2.0 * self.spans()[0] * self.first_frequency_hz()
    }

    /// Mode shapes and slopes at one point (allocates: for set-up and reporting).
    pub fn shapes_and_slopes_at(&self, x: f64, rail: usize) -> (Vec<f64>, Vec<f64>) {
        let n = self.modes();
        let mut phi = vec![0.0; n];
        let mut dphi = vec![0.0; n];
        match &self.shapes {
            ModeShapes::Sine(s) => s.eval::<true>(x, rail, &mut phi, &mut dphi),
            ModeShapes::Hermite(h) => h.eval::<true>(x, rail, &mut phi, &mut dphi),
        }
        (phi, dphi)
    }

    /// The first `n` modes only.
    pub fn truncated(&self, n: usize) -> ModalModel {
        let n = n.min(self.modes());
        let keep = |v: &Vec<f64>, all: usize| -> Vec<f64> {
            v.chunks(all).flat_map(|node| node[..n].to_vec()).collect()
        };
        let shapes = match &self.shapes {
            ModeShapes::Sine(s) => ModeShapes::Sine(SineShapes {
                modes: n,
                ..s.clone()
            }),
            ModeShapes::Hermite(h) => ModeShapes::Hermite(HermiteShapes {
                modes: n,
                value: h.value.iter().map(|v| keep(v, h.modes)).collect(),
                slope: h.slope.iter().map(|v| keep(v, h.modes)).collect(),
                ..h.clone()
            }),
        };
        let bending = self.bending.clone().map(|mut b| {
            for e in &mut b.effects {
                e.coefficient.truncate(n);
            }
            b
        });
        let mut model = ModalModel {
            omega: self.omega[..n].to_vec(),
            kinds: self.kinds[..n].to_vec(),
            shapes,
            bending,
            ..self.clone()
        };
        model.refresh_moment_residuals();
        model
    }

    /// Tracks the beam's other load effects (`Bending::effects`) beside its mid-span
    /// moments: their lines join the shapes' influence lines, and `effect_rows` gives their
    /// rows. A model without them is left as it is.
    pub fn track_load_effects(&mut self) {
        let Some(b) = &mut self.bending else {
            return;
        };
        if b.effects_tracked || b.effects.is_empty() {
            return;
        }
        b.effects_tracked = true;
        let effects = b.effects.clone();
        match &mut self.shapes {
            ModeShapes::Sine(s) => {
                s.lines = effects
                    .iter()
                    .map(|e| match e.smooth {
                        SmoothLine::Linear { a, b } => SineLine {
                            a,
                            b,
                            section: e.section,
                            kink: e.kink,
                            step: e.step,
                        },
                        SmoothLine::Nodes { .. } => {
                            unreachable!("a simple span's lines are straight")
                        }
                    })
                    .collect();
            }
            ModeShapes::Hermite(h) => {
                let Some(inf) = &mut h.influence else {
                    return;
                };
                let (m0, extra) = (inf.sections.len(), effects.len());
                let nodes = h.x[0].len();
                let m = m0 + extra;
                let mut value = vec![0.0; nodes * m];
                let mut slope = vec![0.0; nodes * m];
                for k in 0..nodes {
                    value[k * m..k * m + m0].copy_from_slice(&inf.value[k * m0..(k + 1) * m0]);
                    slope[k * m..k * m + m0].copy_from_slice(&inf.slope[k * m0..(k + 1) * m0]);
                    for (j, e) in effects.iter().enumerate() {
                        let SmoothLine::Nodes { value: v, slope: t } = &e.smooth else {
                            unreachable!("an FE beam's lines are on its nodes");
                        };
                        value[k * m + m0 + j] = v[k];
                        slope[k * m + m0 + j] = t[k];
                    }
                }
                inf.value = value;
                inf.slope = slope;
                inf.sections.extend(effects.iter().map(|e| e.section));
                inf.kink.extend(effects.iter().map(|e| e.kink));
                inf.step.extend(effects.iter().map(|e| e.step));
            }
        }
        self.refresh_moment_residuals();
    }

    /// The tracked load effects beyond the mid-span moments (empty unless
    /// `track_load_effects` was called on a beam that has them).
    pub fn tracked_effects(&self) -> &[LoadEffect] {
        match &self.bending {
            Some(b) if b.effects_tracked => &b.effects,
            _ => &[],
        }
    }

    /// Rows of the tracked load effects beyond the mid-span moments, as the trackers take
    /// them (effects × modes): −e_i = ω_i² c_i, so that a row's "downward" maximum is the
    /// effect's maximum.
    pub fn effect_rows(&self) -> Vec<f64> {
        self.tracked_effects()
            .iter()
            .flat_map(|e| {
                e.coefficient
                    .iter()
                    .zip(&self.omega)
                    .map(|(c, w)| c * w * w)
            })
            .collect()
    }

    /// The exact static influence line of every tracked effect row (mid-span moments, then
    /// `tracked_effects`) at x on line 0, per unit downward force: residual plus the modes'
    /// share (allocates; for set-up and reporting).
    pub fn effect_influence(&self, x: f64) -> Vec<f64> {
        self.effect_influences(&[x]).remove(0)
    }

    /// `effect_influence` at every x of `xs`.
    pub fn effect_influences(&self, xs: &[f64]) -> Vec<Vec<f64>> {
        let n = self.modes();
        let c = self.residual_coefficients();
        xs.iter()
            .map(|&x| {
                let r = self.moment_residual_at(x, 0);
                let phi = self.shapes_at(x, 0);
                r.iter()
                    .enumerate()
                    .map(|(j, rj)| rj + (0..n).map(|i| c[j * n + i] * phi[i]).sum::<f64>())
                    .collect()
            })
            .collect()
    }

    /// Mode shapes at one point (allocates: for set-up and reporting, not the time loop).
    pub fn shapes_at(&self, x: f64, rail: usize) -> Vec<f64> {
        self.shapes_and_slopes_at(x, rail).0
    }

    /// The mid-spans' moment residuals R_j(x) on rail line `rail` (`ShapeEval::eval_residual`;
    /// empty without a beam; allocates).
    pub fn moment_residual_at(&self, x: f64, rail: usize) -> Vec<f64> {
        let m = if self.bending.is_some() {
            self.mid_spans().len() + self.tracked_effects().len()
        } else {
            0
        };
        let (n, mut r) = (self.modes(), vec![0.0; m]);
        let (mut phi, mut slope) = (vec![0.0; n], vec![0.0; n]);
        self.eval_residual_into(x, rail, &mut phi, &mut slope, &mut r);
        r
    }

    /// φ(x) and the moment residuals into the caller's buffers (`ShapeEval::eval_residual`
    /// on whichever shapes the model has; for set-up loops such as the static crawl).
    pub fn eval_residual_into(
        &self,
        x: f64,
        rail: usize,
        phi: &mut [f64],
        slope: &mut [f64],
        residual: &mut [f64],
    ) {
        match &self.shapes {
            ModeShapes::Sine(s) => s.eval_residual::<false>(x, rail, phi, slope, residual),
            ModeShapes::Hermite(h) => h.eval_residual::<false>(x, rail, phi, slope, residual),
        }
    }

    /// Recomputes the moments' residual influence lines for the retained modes (after the
    /// modes were built or truncated): c_ji = row_ji / ω_i² from the moment rows, then
    /// R̃_j = S_j − Σ_i c_ji φ_i at every node (the sine shapes keep the c_i).
    pub fn refresh_moment_residuals(&mut self) {
        let c = self.residual_coefficients();
        let n = self.modes();
        match &mut self.shapes {
            ModeShapes::Sine(s) => s.residual_rows = c,
            ModeShapes::Hermite(h) => {
                let Some(inf) = &mut h.influence else {
                    return;
                };
                let m = inf.sections.len();
                let nodes = h.x[0].len();
                inf.residual_value = vec![0.0; nodes * m];
                inf.residual_slope = vec![0.0; nodes * m];
                for k in 0..nodes {
                    let v = &h.value[0][k * n..(k + 1) * n];
                    let t = &h.slope[0][k * n..(k + 1) * n];
                    for j in 0..m {
                        let cj = &c[j * n..(j + 1) * n];
                        let dv: f64 = cj.iter().zip(v).map(|(a, b)| a * b).sum();
                        let dt: f64 = cj.iter().zip(t).map(|(a, b)| a * b).sum();
                        inf.residual_value[k * m + j] = inf.value[k * m + j] - dv;
                        inf.residual_slope[k * m + j] = inf.slope[k * m + j] - dt;
                    }
                }
            }
        }
    }

    /// The modes' share c_ji of every tracked line (line-major, modes each): the mid-span
    /// moments' row_ji / ω_i², then the tracked effects' ⟨IL, φ_i⟩.
    fn residual_coefficients(&self) -> Vec<f64> {
        let n = self.modes();
        let rows = self.mid_span_moment_rows();
        let mut c: Vec<f64> = (0..rows.len())
            .map(|k| rows[k] / (self.omega[k % n] * self.omega[k % n]))
            .collect();
        for e in self.tracked_effects() {
            c.extend(&e.coefficient[..n]);
        }
        c
    }

    /// Curvatures φ″_i(x) of every mode (at a node of the FE beam, the mean of the two
    /// elements' values; allocates).
    pub fn curvatures_at(&self, x: f64, rail: usize) -> Vec<f64> {
        match &self.shapes {
            ModeShapes::Sine(s) => {
                let phi = self.shapes_at(x, rail);
                (0..s.modes)
                    .map(|i| -((i + 1) as f64 * std::f64::consts::PI / s.length).powi(2) * phi[i])
                    .collect()
            }
            ModeShapes::Hermite(h) => h.curvatures(x, rail),
        }
    }

    /// Per span, the tracked row of the mid-span sagging moment M = EI w″ = EI Σ φ″_i q_i,
    /// as −EI φ″_i(x_mid) so that the trackers' "downward" maximum is the sagging maximum
    /// (spans × modes; empty without a beam).
    pub fn mid_span_moment_rows(&self) -> Vec<f64> {
        let Some(b) = &self.bending else {
            return Vec::new();
        };
        self.mid_spans()
            .iter()
            .zip(&b.ei)
            .flat_map(|(&x, &ei)| self.curvatures_at(x, 0).into_iter().map(move |k| -ei * k))
            .collect()
    }

    /// Per span, the relative error of the retained modes' static mid-span moment under a
    /// unit force there: 1 − M_modes / M_exact (positive: the modes underestimate). The
    /// moment converges more slowly with the modes than the deflection: this is the share
    /// the static correction (`ShapeEval::eval_residual`) supplies. Empty without a beam.
    pub fn moment_truncation(&self) -> Vec<f64> {
        let Some(b) = &self.bending else {
            return Vec::new();
        };
        let n = self.modes();
        let rows = self.mid_span_moment_rows();
        self.mid_spans()
            .iter()
            .enumerate()
            .map(|(j, &x)| {
                let phi = self.shapes_at(x, 0);
                // q_i = −φ_i(x) / ω_i² under F = −1; M = −row · q.
                let m: f64 = (0..n)
                    .map(|i| rows[j * n + i] * phi[i] / (self.omega[i] * self.omega[i]))
                    .sum();
                1.0 - m / b.unit_moment[j]
            })
            .collect()
    }
}

/// Span boundaries 0, l₁, l₁ + l₂, … of a multi-span structure.
pub fn span_ends(spans: &[f64]) -> Vec<f64> {
    let mut ends = vec![0.0];
    for l in spans {
        ends.push(ends[ends.len() - 1] + l);
    }
    ends
}

/// A mode's kind from its values along the rail lines (node-major tables, as
/// [`HermiteShapes::value`]): "torsion" when the two outer lines move more in opposition
/// than together, else "bending" (also with a single line, which cannot tell torsion).
pub fn line_kind(values: &[Vec<f64>], mode: usize, modes: usize) -> &'static str {
    if values.len() < 2 {
        return "bending";
    }
    let (l, r) = (&values[0], &values[values.len() - 1]);
    let (mut sym, mut anti) = (0.0, 0.0);
    for (a, b) in l
        .iter()
        .skip(mode)
        .step_by(modes)
        .zip(r.iter().skip(mode).step_by(modes))
    {
        sym += (a + b).powi(2);
        anti += (a - b).powi(2);
    }
    if anti > sym { "torsion" } else { "bending" }
}

/// Calls `f` with the concrete shape evaluator, so that generic code is monomorphised
/// once per run instead of matching on the representation inside the time loop.
pub fn with_shapes<R>(model: &ModalModel, f: impl ShapeVisitor<Output = R>) -> R {
    match &model.shapes {
        ModeShapes::Sine(s) => f.visit(s),
        ModeShapes::Hermite(h) => f.visit(h),
    }
}

/// A generic closure over the shape evaluator (Rust closures cannot be generic).
pub trait ShapeVisitor {
    type Output;
    fn visit<S: ShapeEval>(self, shapes: &S) -> Self::Output;
}
