//! The EN 1991-2 dynamic check of a train sweep (§6.4.6): per train, the largest deck
//! acceleration over the speeds and over the whole deck (and where), and φ′dyn of every
//! load effect — the mid-span deflections, the bending moments at mid-span and over the
//! supports, the shears and the reactions at the supports; then per effect the design
//! value of eq. (6.17), (1 + φ′dyn + s φ″) × the train's static effect, against
//! Φ × α × (LM71 "+" SW/0), and which governs.
//!
//! No missed peaks: the deck is tracked at every node (a fine grid on analytic shapes);
//! each train's free vibration after it leaves is followed until no later peak can pass
//! the envelope (`stepper::free_vibration`); and the speeds are refined around every peak of
//! each train's curves — and at the resonance speeds its axle pattern predicts — until the
//! peak's bracket is a small fraction of the resonance's width.
//!
//! Converged or flagged: every speed runs at dt and dt/2. Each train's peak acceleration
//! and the dynamic peak of each effect family carry the relative change between the two as
//! their error estimate, and are flagged when it exceeds the tolerance.

use crate::backend::{Executor, Prepared, run_sweep_on};
use crate::batch::ScenarioBatch;
use crate::config::{AxisName, Sweep};
use crate::error::{InputError, Result};
use crate::metrics::{ScenarioResult, Status};
use crate::model::en1991::{self as code, Keys, SampledLine};
use crate::model::modal_model::{LoadEffectKind, ModalModel, ModeShapes};
use crate::model::vehicle::VehicleKind;

/// Settings of the check.
#[derive(Debug, Clone, Copy)]
pub struct En1991Options {
    /// The choices the standard leaves to the engineer (`[en1991]`).
    pub keys: Keys,
    /// Largest relative change between dt and dt/2 that counts as converged.
    pub tolerance: f64,
    /// Refine the speeds around each train's peaks.
    pub refine: bool,
}

impl En1991Options {
    /// The sweep's `[en1991]` keys, converged to 1 %, speeds refined.
    pub fn of(sweep: &Sweep) -> En1991Options {
        En1991Options {
            keys: sweep.en1991,
            tolerance: 0.01,
            refine: true,
        }
    }

    /// The deck-acceleration limit (m/s²): 3.5 ballasted, 5 direct fastening.
    pub fn limit(&self) -> f64 {
        self.keys.track.acceleration_limit()
    }
}

/// What kind of load effect a tracked row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    Deflection,
    MidSpanMoment,
    SupportMoment,
    Shear,
    Reaction,
    /// The hogging moment at a mid-span (loads on other spans; the reversal in free
    /// vibration).
    MidSpanHogging,
}

impl Family {
    pub const ALL: [Family; 6] = [
        Family::Deflection,
        Family::MidSpanMoment,
        Family::SupportMoment,
        Family::Shear,
        Family::Reaction,
        Family::MidSpanHogging,
    ];

    /// Its column-name form (`phi_dyn_…`).
    pub fn key(self) -> &'static str {
        match self {
            Family::Deflection => "deflection",
            Family::MidSpanMoment => "moment",
            Family::SupportMoment => "support_moment",
            Family::Shear => "shear",
            Family::Reaction => "reaction",
            Family::MidSpanHogging => "hogging",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Family::Deflection => "m",
            Family::MidSpanMoment | Family::SupportMoment | Family::MidSpanHogging => "N·m",
            Family::Shear | Family::Reaction => "N",
        }
    }
}

/// One tracked load effect: its name, where, what kind.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectRow {
    pub name: String,
    /// Its column-name form: `deflection_1`, `moment_1`, `moment_s2`, `reaction_s1`,
    /// `shear_1_s1` (spans and supports from 1).
    pub key: String,
    pub x: f64,
    pub family: Family,
}

/// One train's peak of one family of effects: the largest φ′dyn over its effects and the
/// speeds, where and at which speed, and the relative change of that effect's dynamic peak
/// from dt to dt/2.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyPeak {
    pub family: Family,
    /// NaN where the structure has no effect of the family.
    pub phi_dyn: f64,
    pub speed_kmh: f64,
    pub effect: String,
    pub dt_change: f64,
}

/// One train's envelope over the speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainEnvelope {
    pub train: &'static str,
    /// Largest |deck acceleration| over speeds and the whole deck (m/s²), at dt/2.
    pub max_deck_accel: f64,
    pub speed_kmh_at_max: f64,
    /// Where on the deck (m from the start of the structure).
    pub x_at_max: f64,
    /// |a(dt) − a(dt/2)| / a(dt/2) of the peak.
    pub accel_dt_change: f64,
    /// Per family (`Family::ALL` order).
    pub families: Vec<FamilyPeak>,
    /// The peak acceleration within the limit.
    pub passes: bool,
    /// Every dt change within the tolerance and every free vibration followed to its end.
    pub converged: bool,
    /// Scenarios of this train that did not finish ok (unconverged or non-finite).
    pub failed_scenarios: usize,
    /// Scenarios whose free vibration could not be closed (a later peak is possible).
    pub open_windows: usize,
    /// Speeds run: the sweep's, and those the refinement added.
    pub speeds: usize,
    pub refined_speeds: usize,
    /// The bracket of the acceleration peak's speed after refinement (km/h): the true
    /// peak lies within it.
    pub peak_bracket_kmh: f64,
}

impl TrainEnvelope {
    pub fn family(&self, f: Family) -> &FamilyPeak {
        &self.families[Family::ALL.iter().position(|&g| g == f).unwrap_or(0)]
    }
}

/// One load effect's design comparison of eq. (6.17).
#[derive(Debug, Clone, PartialEq)]
pub struct EffectEnvelope {
    pub row: EffectRow,
    /// The largest static effect of a train of the sweep (its crawl).
    pub static_train: f64,
    /// The largest dynamic effect over the trains and speeds.
    pub dynamic: f64,
    /// The train whose design value governs, and its φ′dyn.
    pub train: &'static str,
    pub phi_dyn: f64,
    /// max over the trains of (1 + φ′dyn + s φ″) × static effect.
    pub design_dynamic: f64,
    /// α × LM71's and α × SW/0's largest static effect (SW/0: continuous beams; else NaN).
    pub lm71: f64,
    pub sw0: f64,
    /// Φ × max(α LM71, α SW/0).
    pub design_static: f64,
    /// "trains" or "LM71" / "SW/0": the larger design value.
    pub governs: &'static str,
}

/// The check's report.
#[derive(Debug, Clone)]
pub struct En1991Report {
    pub trains: Vec<TrainEnvelope>,
    pub critical: usize,
    pub effects: Vec<EffectEnvelope>,
    /// Every speed run, per train at dt/2: (speed km/h, max deck acceleration, largest
    /// dynamic ratio y_dyn / y_stat of the effects, refined).
    pub curves: Vec<Vec<SpeedPoint>>,
    pub options: En1991Options,
    /// dt/2, the step of the reported values.
    pub dt: f64,
    /// L_Φ, n₀ (Hz), the speed φ″ is taken at (m/s), φ″, Φ.
    pub determinant_length: f64,
    pub n0: f64,
    pub max_speed: f64,
    pub phi_irregularity: f64,
    pub dynamic_factor: f64,
    /// The deck points tracked for the acceleration (besides mid-spans and monitors).
    pub deck_points: usize,
    /// The largest share of a static mid-span moment that the retained modes alone miss
    /// and their static correction supplies (NaN without moments).
    pub moment_truncation: f64,
}

/// One speed of one train.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedPoint {
    pub speed_kmh: f64,
    pub max_deck_accel: f64,
    /// Where on the deck (m).
    pub x_at_max: f64,
    pub max_ratio: f64,
    pub refined: bool,
    /// The dynamic peak of every effect row (`En1991Report::effects` order).
    pub effects: Vec<f64>,
}

/// Most points of the deck whose acceleration is tracked.
pub const MAX_DECK_POINTS: usize = 400;
/// Refinement levels at most (each halves a peak's bracket).
const MAX_LEVELS: usize = 12;
/// The peaks refined: those of at least this share of their curve's largest sample.
const PEAK_SHARE: f64 = 0.7;

/// Runs the check of `sweep` on `exec`.
pub fn check(sweep: &Sweep, opts: &En1991Options, exec: &Executor) -> Result<En1991Report> {
    if !sweep.bridges.is_empty() {
        // The check and its report are one structure's: run it per bridge.
        return Err(InputError::new(
            sweep.file.display().to_string(),
            "sweep.bridge",
            "(a bridges file)",
            "one structure: en1991 checks one bridge (give its spans and section in [structure]); `run` sweeps the file",
        )
        .into());
    }
    let names = train_names(sweep)?;
    let speed_axis = sweep
        .axes
        .iter()
        .position(|a| {
            matches!(
                a.name,
                AxisName::Speed | AxisName::SpeedKmh | AxisName::SpeedRatio
            )
        })
        .ok_or_else(|| {
            InputError::new(
                sweep.file.display().to_string(),
                "sweep",
                "(no speed axis)",
                "a speed or speed_kmh axis: the check is an envelope over speeds",
            )
        })?;
    let (coarse_sweep, deck_points) = check_sweep(sweep);
    let fine_sweep = coarse_sweep.with_dt(0.5 * sweep.settings.newmark.dt);
    let rows = effect_rows(&coarse_sweep);
    // The sweep's own speeds, at dt and dt/2.
    let coarse = run_sweep_on(&coarse_sweep, exec)?;
    let fine = run_sweep_on(&fine_sweep, exec)?;
    let mut samples: Vec<Sample> = (0..coarse.batch.len())
        .map(|j| Sample {
            group: group_of(&coarse_sweep, &coarse.batch, j, speed_axis),
            train: coarse.batch.train_of(&coarse_sweep, j).unwrap_or(0),
            template: j,
            speed: coarse.batch.speed[j],
            refined: false,
            coarse: Values::of(&coarse.results[j], &coarse_sweep, &rows),
            fine: Values::of(&fine.results[j], &coarse_sweep, &rows),
        })
        .collect();
    if opts.refine {
        let prepared = (exec.prepare(&coarse_sweep)?, exec.prepare(&fine_sweep)?);
        refine(
            &coarse_sweep,
            &fine_sweep,
            &coarse.batch,
            &prepared,
            &rows,
            &mut samples,
        )?;
    }
    Ok(reduce(
        &coarse_sweep,
        &names,
        &rows,
        &samples,
        opts,
        fine_sweep.settings.newmark.dt,
        deck_points,
    ))
}

/// The trains: those of a train sweep, or the sweep's one train of sprung vehicles.
fn train_names(sweep: &Sweep) -> Result<Vec<&'static str>> {
    let file = sweep.file.display().to_string();
    if sweep.vehicle.kind == VehicleKind::Train {
        return Ok(sweep.trains.iter().map(|t| t.name).collect());
    }
    if sweep.vehicle.needs_sprung_stepper() {
        let v = &sweep.vehicle;
        let name = if v.kind == VehicleKind::Consist {
            let n: usize = v.sprung.consist.iter().map(|m| m.1.sprung.vehicles).sum();
            format!("consist of {n}")
        } else {
            format!("{} × {}", v.sprung.vehicles, v.kind.as_str())
        };
        return Ok(vec![Box::leak(name.into_boxed_str())]);
    }
    Err(InputError::new(
        &file,
        "car.model",
        sweep.vehicle.kind.as_str(),
        "\"train\" or a sprung vehicle (quarter_car, half_car, rail_vehicle, or car.vehicles > 1): the EN 1991-2 check sweeps trains",
    )
    .into())
}

/// The sweep as the check runs it: every load effect tracked, the deck's points added to
/// the monitor points (their count returned).
fn check_sweep(sweep: &Sweep) -> (Sweep, usize) {
    let mut s = sweep.clone();
    let deck = deck_points(&s.modal_model);
    let count = deck.len();
    let adapt = |st: &mut Sweep| {
        st.modal_model.track_load_effects();
        st.monitor.extend(&deck);
    };
    adapt(&mut s);
    for st in &mut s.states {
        adapt(st);
    }
    (s, count)
}

/// The points of the deck whose acceleration the check tracks: every node of the shapes'
/// first line (the FE mesh), or 40 per span on analytic shapes; at most `MAX_DECK_POINTS`
/// (evenly chosen), the supports left out (they do not move).
pub fn deck_points(model: &ModalModel) -> Vec<f64> {
    let tol = 1e-9 * model.length;
    let mut x: Vec<f64> = match &model.shapes {
        ModeShapes::Hermite(h) => h.x[0].clone(),
        ModeShapes::Sine(_) => (0..=40 * model.spans().len())
            .map(|k| model.length * k as f64 / (40 * model.spans().len()) as f64)
            .collect(),
    };
    x.retain(|p| model.supports.iter().all(|s| (s - p).abs() > tol));
    if x.len() > MAX_DECK_POINTS {
        let n = x.len();
        x = (0..MAX_DECK_POINTS)
            .map(|k| x[k * (n - 1) / (MAX_DECK_POINTS - 1)])
            .collect();
    }
    x
}

/// The effect rows of a check sweep, in the order of a result's `Values::rows`: the
/// mid-span deflections, the mid-span moments, then the model's tracked effects.
pub fn effect_rows(sweep: &Sweep) -> Vec<EffectRow> {
    let model = &sweep.modal_model;
    let mids = model.mid_spans();
    let mut rows: Vec<EffectRow> = mids
        .iter()
        .enumerate()
        .map(|(j, &x)| EffectRow {
            name: format!("deflection at mid-span {}", j + 1),
            key: format!("deflection_{}", j + 1),
            x,
            family: Family::Deflection,
        })
        .collect();
    if model.bending.is_some() {
        rows.extend(mids.iter().enumerate().map(|(j, &x)| EffectRow {
            name: format!("moment at mid-span {}", j + 1),
            key: format!("moment_{}", j + 1),
            x,
            family: Family::MidSpanMoment,
        }));
        rows.extend(model.tracked_effects().iter().map(|e| EffectRow {
            name: e.kind.name(),
            key: e.kind.key(),
            x: e.section,
            family: match e.kind {
                LoadEffectKind::SupportMoment { .. } => Family::SupportMoment,
                LoadEffectKind::MidSpanHogging { .. } => Family::MidSpanHogging,
                LoadEffectKind::Shear { .. } => Family::Shear,
                LoadEffectKind::Reaction { .. } => Family::Reaction,
            },
        }));
    }
    rows
}

/// What one scenario gives the check.
#[derive(Debug, Clone)]
struct Values {
    ok: bool,
    closed: bool,
    accel: f64,
    /// The deflection row of the peak acceleration (mid-spans, then monitors and deck).
    accel_point: usize,
    /// Dynamic peak and static (crawl) value of every effect row.
    dynamic: Vec<f64>,
    statics: Vec<f64>,
    /// The largest y_dyn / y_stat of the effects that load the structure statically (not a
    /// mid-span's hogging, whose static value is small beside its reversal in free
    /// vibration).
    max_ratio: f64,
}

impl Values {
    fn of(r: &ScenarioResult, sweep: &Sweep, rows: &[EffectRow]) -> Values {
        let spans = sweep.modal_model.supports.len() - 1;
        let m = &r.metrics;
        let (accel_point, accel) =
            m.max_deck_accel
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |best, x| if x.1 > best.1 { x } else { best },
                );
        let dynamic: Vec<f64> = m.max_down[..spans]
            .iter()
            .chain(&m.max_moment)
            .copied()
            .collect();
        let statics: Vec<f64> = r.static_down[..spans]
            .iter()
            .chain(&r.static_moment)
            .copied()
            .collect();
        let max_ratio = dynamic
            .iter()
            .zip(&statics)
            .zip(rows)
            .filter(|((_, s), row)| **s > 0.0 && row.family != Family::MidSpanHogging)
            .map(|((d, s), _)| d / s)
            .fold(f64::NAN, f64::max);
        Values {
            ok: m.status() == Status::Ok,
            closed: m.free_vibration.is_none_or(|t| t.closed),
            accel,
            accel_point,
            dynamic,
            statics,
            max_ratio,
        }
    }
}

/// One speed of one group (a train with the sweep's other axes at fixed values).
#[derive(Debug, Clone)]
struct Sample {
    group: Vec<usize>,
    /// The train's index among the check's trains.
    train: usize,
    /// A scenario of the sweep's own batch in the same group (the refinement's template).
    template: usize,
    speed: f64,
    refined: bool,
    coarse: Values,
    fine: Values,
}

/// The indices of scenario `j`'s axes other than the speed's: its group.
fn group_of(sweep: &Sweep, batch: &ScenarioBatch, j: usize, speed_axis: usize) -> Vec<usize> {
    let mut idx = Vec::new();
    crate::config::axes::decompose(&sweep.axes, batch.first_id + j, &mut idx);
    idx.remove(speed_axis);
    idx
}

/// Adds speeds around every peak of each group's curves (the deck acceleration and the
/// largest dynamic ratio) and, at the first level, at the resonance speeds the train's
/// axle pattern predicts, until each peak's bracket is within `resolution`: a peak narrower
/// than the sweep's speed step is found, and the reported peak is within ~0.1 % of the
/// true one.
fn refine(
    coarse_sweep: &Sweep,
    fine_sweep: &Sweep,
    base: &ScenarioBatch,
    (coarse, fine): &(Prepared, Prepared),
    rows: &[EffectRow],
    samples: &mut Vec<Sample>,
) -> Result<()> {
    let (v_lo, v_hi) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
            (a.min(s.speed), b.max(s.speed))
        });
    let mut groups: Vec<Vec<usize>> = samples.iter().map(|s| s.group.clone()).collect();
    groups.sort();
    groups.dedup();
    for level in 0..MAX_LEVELS {
        let mut wanted: Vec<(usize, f64)> = Vec::new(); // (template, speed)
        for g in &groups {
            let mut idx: Vec<usize> = (0..samples.len())
                .filter(|&k| &samples[k].group == g)
                .collect();
            idx.sort_by(|&a, &b| samples[a].speed.total_cmp(&samples[b].speed));
            let speeds: Vec<f64> = idx.iter().map(|&k| samples[k].speed).collect();
            let template = samples[idx[0]].template;
            let zeta = base.damping_ratio[template];
            // A bracket is fine enough within ζ v / 20 (ζ v is the resonance's half-power
            // half-width in speed): the sampled peak is then within ~0.1 % of the true one.
            let resolution = |v: f64| v * if zeta > 0.0 { zeta / 20.0 } else { 1e-4 };
            let curves: [Vec<f64>; 2] = [
                idx.iter().map(|&k| samples[k].fine.accel).collect(),
                idx.iter().map(|&k| samples[k].fine.max_ratio).collect(),
            ];
            for curve in &curves {
                // Only peaks that could be the envelope's: a peak sampled at under 70 % of
                // the curve's largest sample is not (a narrow resonance between samples
                // is seeded at its predicted speed, below).
                let top = curve.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                for k in 0..speeds.len() {
                    let left = if k > 0 {
                        curve[k - 1]
                    } else {
                        f64::NEG_INFINITY
                    };
                    let right = curve.get(k + 1).copied().unwrap_or(f64::NEG_INFINITY);
                    let peak = curve[k] >= left && curve[k] >= right && curve[k].is_finite();
                    if !peak || curve[k] < PEAK_SHARE * top {
                        continue;
                    }
                    for other in [k.wrapping_sub(1), k + 1] {
                        let Some(&vo) = speeds.get(other) else {
                            continue;
                        };
                        if (vo - speeds[k]).abs() > 2.0 * resolution(speeds[k]) {
                            wanted.push((template, 0.5 * (vo + speeds[k])));
                        }
                    }
                }
            }
            if level == 0 {
                for v in resonance_speeds(coarse_sweep, base, template, v_lo, v_hi) {
                    let near = speeds.iter().any(|s| (s - v).abs() <= resolution(v));
                    if !near {
                        wanted.push((template, v));
                    }
                }
            }
        }
        wanted.sort_by(|a, b| (a.0, a.1).partial_cmp(&(b.0, b.1)).unwrap());
        wanted.dedup_by(|a, b| a.0 == b.0 && (a.1 - b.1).abs() <= 1e-9 * a.1);
        if wanted.is_empty() {
            break;
        }
        let templates: Vec<usize> = wanted.iter().map(|w| w.0).collect();
        let run = |sweep: &Sweep, prepared: &Prepared| -> Result<Vec<ScenarioResult>> {
            let mut b = base.select(&templates);
            for (k, w) in wanted.iter().enumerate() {
                b.set_speed(sweep, k, w.1);
            }
            prepared.run(&b)
        };
        let (rc, rf) = (run(coarse_sweep, coarse)?, run(fine_sweep, fine)?);
        for (k, &(template, speed)) in wanted.iter().enumerate() {
            let like = &samples[samples
                .iter()
                .position(|s| s.template == template)
                .unwrap_or(0)];
            samples.push(Sample {
                group: like.group.clone(),
                train: like.train,
                template,
                speed,
                refined: true,
                coarse: Values::of(&rc[k], coarse_sweep, rows),
                fine: Values::of(&rf[k], coarse_sweep, rows),
            });
        }
    }
    Ok(())
}

/// The speeds where a train's axle pattern resonates a retained mode: v = f_i λ, λ a
/// wavelength at which the train's load signature |Σ_a P_a e^{−2πi x_a/λ}| / Σ_a P_a has a
/// local maximum of at least ½ (the coach length D and its fractions D/j for the HSLM
/// trains), within the sweep's speed range.
fn resonance_speeds(
    sweep: &Sweep,
    base: &ScenarioBatch,
    template: usize,
    v_lo: f64,
    v_hi: f64,
) -> Vec<f64> {
    let Some(t) = base.train_of(sweep, template) else {
        return Vec::new();
    };
    let axles = &sweep.trains[t].axles;
    let total: f64 = axles.iter().map(|a| a.load).sum();
    let signature = |lambda: f64| {
        let (mut re, mut im) = (0.0, 0.0);
        for a in axles {
            let (s, c) = (2.0 * std::f64::consts::PI * a.offset / lambda).sin_cos();
            re += a.load * c;
            im -= a.load * s;
        }
        re.hypot(im) / total
    };
    let mut out = Vec::new();
    for &w in &sweep.modal_model.omega {
        let f = w / (2.0 * std::f64::consts::PI);
        let (l_lo, l_hi) = (v_lo / f, v_hi / f);
        let n = 2000;
        let at = |k: usize| l_lo * (l_hi / l_lo).powf(k as f64 / n as f64);
        let s: Vec<f64> = (0..=n).map(|k| signature(at(k))).collect();
        for k in 1..n {
            if s[k] >= 0.5 && s[k] >= s[k - 1] && s[k] >= s[k + 1] {
                out.push(f * at(k));
            }
        }
    }
    out
}

/// The envelopes of the samples.
fn reduce(
    sweep: &Sweep,
    names: &[&'static str],
    rows: &[EffectRow],
    samples: &[Sample],
    opts: &En1991Options,
    dt: f64,
    deck_points: usize,
) -> En1991Report {
    let model = &sweep.modal_model;
    let positions: Vec<f64> = model
        .mid_spans()
        .into_iter()
        .chain(sweep.monitor.iter().copied())
        .collect();
    let spans = model.spans();
    let l_phi = opts
        .keys
        .determinant_length
        .unwrap_or_else(|| code::determinant_length(&spans));
    let n0 = model.first_frequency_hz();
    let max_speed = samples.iter().map(|s| s.speed).fold(0.0, f64::max);
    let phi2 = code::irregularity_allowance(l_phi, n0, max_speed);
    let big_phi = code::dynamic_factor(opts.keys.maintenance, l_phi);
    let share = opts.keys.irregularity_share;
    let change = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-300);
    let mut trains = Vec::new();
    let mut curves = Vec::new();
    // Per train and effect row: (static, dynamic at dt/2, φ′).
    let mut per_train: Vec<Vec<(f64, f64)>> = Vec::new();
    for (t, &name) in names.iter().enumerate() {
        let mine: Vec<&Sample> = samples.iter().filter(|s| s.train == t).collect();
        let failed = mine.iter().filter(|s| !(s.coarse.ok && s.fine.ok)).count();
        let open = mine
            .iter()
            .filter(|s| !(s.coarse.closed && s.fine.closed))
            .count();
        let usable: Vec<&&Sample> = mine.iter().filter(|s| s.coarse.ok && s.fine.ok).collect();
        let best = |f: &dyn Fn(&Values) -> f64, dt2: bool| -> Option<&&Sample> {
            usable
                .iter()
                .copied()
                .filter(|s| f(if dt2 { &s.fine } else { &s.coarse }).is_finite())
                .max_by(|a, b| {
                    let (x, y) = if dt2 {
                        (&a.fine, &b.fine)
                    } else {
                        (&a.coarse, &b.coarse)
                    };
                    f(x).total_cmp(&f(y))
                })
        };
        let accel = |v: &Values| v.accel;
        let (max_a, a_speed, a_x, a_change) = match (best(&accel, true), best(&accel, false)) {
            (Some(f), Some(c)) => (
                f.fine.accel,
                f.speed,
                positions
                    .get(f.fine.accel_point)
                    .copied()
                    .unwrap_or(f64::NAN),
                change(c.coarse.accel, f.fine.accel),
            ),
            _ => (f64::NAN, f64::NAN, f64::NAN, f64::NAN),
        };
        // The bracket of the acceleration peak: its neighbours among the speeds run.
        let mut speeds: Vec<f64> = mine.iter().map(|s| s.speed).collect();
        speeds.sort_by(f64::total_cmp);
        let k = speeds.iter().position(|&v| v == a_speed).unwrap_or(0);
        let bracket = speeds.get(k + 1).copied().unwrap_or(a_speed)
            - speeds[k.saturating_sub(1).min(speeds.len().saturating_sub(1))];
        let statics: Vec<f64> = usable
            .first()
            .map(|s| s.fine.statics.clone())
            .unwrap_or_else(|| vec![f64::NAN; rows.len()]);
        let mut row_values = Vec::new();
        for r in 0..rows.len() {
            let dynamic = |v: &Values| v.dynamic[r];
            let d_fine = best(&dynamic, true).map_or(f64::NAN, |s| s.fine.dynamic[r]);
            row_values.push((statics[r], d_fine));
        }
        let families = Family::ALL
            .iter()
            .map(|&fam| {
                let mut peak = FamilyPeak {
                    family: fam,
                    phi_dyn: f64::NAN,
                    speed_kmh: f64::NAN,
                    effect: String::new(),
                    dt_change: f64::NAN,
                };
                for (r, row) in rows.iter().enumerate().filter(|(_, r)| r.family == fam) {
                    let s = statics[r];
                    if s.is_nan() || s <= 0.0 {
                        continue;
                    }
                    let dynamic = |v: &Values| v.dynamic[r];
                    let (Some(f), Some(c)) = (best(&dynamic, true), best(&dynamic, false)) else {
                        continue;
                    };
                    let phi = f.fine.dynamic[r] / s - 1.0;
                    if peak.phi_dyn.is_nan() || phi > peak.phi_dyn {
                        peak = FamilyPeak {
                            family: fam,
                            phi_dyn: phi,
                            speed_kmh: 3.6 * f.speed,
                            effect: row.name.clone(),
                            dt_change: change(c.coarse.dynamic[r], f.fine.dynamic[r]),
                        };
                    }
                }
                peak
            })
            .collect::<Vec<_>>();
        let converged = a_change <= opts.tolerance
            && families
                .iter()
                .all(|f| f.phi_dyn.is_nan() || f.dt_change <= opts.tolerance)
            && open == 0;
        let mut curve: Vec<SpeedPoint> = mine
            .iter()
            .filter(|s| s.fine.ok)
            .map(|s| SpeedPoint {
                speed_kmh: 3.6 * s.speed,
                max_deck_accel: s.fine.accel,
                x_at_max: positions
                    .get(s.fine.accel_point)
                    .copied()
                    .unwrap_or(f64::NAN),
                max_ratio: s.fine.max_ratio,
                refined: s.refined,
                effects: s.fine.dynamic.clone(),
            })
            .collect();
        curve.sort_by(|a, b| a.speed_kmh.total_cmp(&b.speed_kmh));
        trains.push(TrainEnvelope {
            train: name,
            max_deck_accel: max_a,
            speed_kmh_at_max: 3.6 * a_speed,
            x_at_max: a_x,
            accel_dt_change: a_change,
            families,
            passes: max_a <= opts.limit(),
            converged,
            failed_scenarios: failed,
            open_windows: open,
            speeds: mine.len(),
            refined_speeds: mine.iter().filter(|s| s.refined).count(),
            peak_bracket_kmh: 3.6 * bracket,
        });
        curves.push(curve);
        per_train.push(row_values);
    }
    let critical = (0..trains.len())
        .max_by(|&a, &b| {
            trains[a]
                .max_deck_accel
                .total_cmp(&trains[b].max_deck_accel)
        })
        .unwrap_or(0);
    let lines = influence_lines(model, rows);
    let effects = rows
        .iter()
        .enumerate()
        .map(|(r, row)| {
            let line = &lines[r];
            let alpha = opts.keys.alpha;
            let lm71 = alpha * code::lm71_effect(line);
            let sw0 = if spans.len() > 1 {
                alpha * code::sw0_effect(line)
            } else {
                f64::NAN
            };
            let design_static =
                big_phi * lm71.max(if sw0.is_nan() { f64::NEG_INFINITY } else { sw0 });
            let (mut train, mut phi, mut design, mut static_train, mut dynamic) = (
                names.first().copied().unwrap_or(""),
                f64::NAN,
                f64::NAN,
                f64::NAN,
                f64::NAN,
            );
            for (t, values) in per_train.iter().enumerate() {
                let (s, d) = values[r];
                if !(s > 0.0 && d.is_finite()) {
                    continue;
                }
                static_train = if static_train.is_nan() {
                    s
                } else {
                    static_train.max(s)
                };
                dynamic = if dynamic.is_nan() { d } else { dynamic.max(d) };
                let value = d + share * phi2 * s;
                if design.is_nan() || value > design {
                    (train, phi, design) = (names[t], d / s - 1.0, value);
                }
            }
            EffectEnvelope {
                row: row.clone(),
                static_train,
                dynamic,
                train,
                phi_dyn: phi,
                design_dynamic: design,
                lm71,
                sw0,
                design_static,
                governs: if design > design_static {
                    "trains"
                } else if sw0 > lm71 {
                    "SW/0"
                } else {
                    "LM71"
                },
            }
        })
        .collect();
    En1991Report {
        trains,
        critical,
        effects,
        curves,
        options: *opts,
        dt,
        determinant_length: l_phi,
        n0,
        max_speed,
        phi_irregularity: phi2,
        dynamic_factor: big_phi,
        deck_points,
        moment_truncation: sweep
            .moment_truncation
            .iter()
            .fold(f64::NAN, |a, &b| a.max(b.abs())),
    }
}

/// Every effect row's static influence line on a fine grid, per unit downward force
/// (shared by the rails of a two-line model): the retained modes' deflection line for a
/// deflection (the dynamic run's static reference uses the same modes), the exact line of
/// the others.
fn influence_lines(model: &ModalModel, rows: &[EffectRow]) -> Vec<SampledLine> {
    let spans = model.spans().len();
    let points = ((model.length / 0.005).ceil() as usize).clamp(2000, 40_000);
    let dx = model.length / points as f64;
    let n = model.modes();
    let lines = model.rails.len();
    let mean_shapes = |x: f64| -> Vec<f64> {
        let mut m = vec![0.0; n];
        for rail in 0..lines {
            for (a, b) in m.iter_mut().zip(model.shapes_at(x, rail)) {
                *a += b / lines as f64;
            }
        }
        m
    };
    let at_mid: Vec<Vec<f64>> = model.mid_spans().iter().map(|&x| mean_shapes(x)).collect();
    let mut values = vec![vec![0.0; points + 1]; rows.len()];
    let xs: Vec<f64> = (0..=points).map(|k| k as f64 * dx).collect();
    let exact = model.effect_influences(&xs);
    for (k, &x) in xs.iter().enumerate() {
        let phi = mean_shapes(x);
        for (r, row) in rows.iter().enumerate() {
            values[r][k] = match row.family {
                Family::Deflection => (0..n)
                    .map(|i| at_mid[r][i] * phi[i] / (model.omega[i] * model.omega[i]))
                    .sum(),
                _ => exact[k][r - spans],
            };
        }
    }
    values
        .into_iter()
        .map(|v| SampledLine {
            x0: 0.0,
            dx,
            values: v,
        })
        .collect()
}
