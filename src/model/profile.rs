//! The track's vertical profile under the wheels: r(x), upward positive, that the contact
//! spring sees (e = lever·y − w − r, ė with ṙ = v r′).
//!
//! A sweep's [`Track`] is one of: smooth, a cosine bump, a sinusoid, a random irregularity
//! profile of a spectrum ([`Roughness`]: ISO 8608 A–H, FRA 1–6, German low/high
//! interference, or an ISO-form spectrum of one's own), or a measured profile from a file.
//! Every non-smooth profile reaches the steppers as the same [`ProfileTable`]: r and r′ at
//! equally spaced nodes along the wheels' path, interpolated by cubic Hermite polynomials
//! (C¹). The CPU steppers and the GPU kernel read the one table, built once per scenario by
//! [`Track::table`], so a profile is the same on both backends, any thread count and any
//! chunking.
//!
//! Random profiles follow the spectral representation method with random frequencies:
//! r(x) = Σ_k A_k cos(2π n_k x + θ_k) over N bins of the band [n_min, n_max] (cycles/m)
//! spaced logarithmically. Each bin carries the spectrum's whole power there,
//! A_k = √(2 ∫_bin G dn) (G the one-sided PSD), times the contact patch's moving-average gain
//! sinc(n_k a); its frequency n_k is drawn inside the bin with a density proportional to G.
//! So every realisation has the band's exact variance, the ensemble's PSD and
//! autocorrelation are the spectrum's own at every frequency and lag, and the profile never
//! repeats: equally spaced frequencies would make it periodic in 1/Δn (182 m for ISO 8608's
//! default band). The phases θ_k = 2π U and the frequencies' places in their bins are drawn
//! by ChaCha8 (a counter-based generator) keyed by the irregularity seed, with the rail line
//! as its stream and k as its counter: a seed is one road (its shape at every class, speed
//! and vehicle: common random numbers), the rails' lines share it (`identical`) or each has
//! its own stream (`independent`). The profile fades in from 0 at x = 0 over `fade_in`
//! metres (raised cosine), so that every wheel starts on level ground.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};

/// r(x) = h/2 (1 − cos 2π (x − x0)/ℓ) on x0 ≤ x ≤ x0 + ℓ, 0 elsewhere.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Bump {
    /// Where it starts, x0 (m, along the structure; it may lie on the approach).
    pub start: f64,
    /// Its length ℓ (m).
    pub length: f64,
    /// Its height h (m, upward positive; negative for a dip).
    pub height: f64,
}

/// r(x) = a sin 2π (x − x0)/λ for x ≥ x0, 0 before.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sinusoid {
    pub amplitude: f64,
    pub wavelength: f64,
    pub start: f64,
}

/// A one-sided displacement PSD G(n) (m²/(cycle/m)) of spatial frequency n (cycles/m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Spectrum {
    /// ISO 8608: G(n) = G_d(n₀) (n/n₀)^(−w), n₀ = 0.1 cycle/m.
    Iso8608 { gd_n0: f64, waviness: f64 },
    /// FRA (US Federal Railroad Administration) vertical profile, class 1–6:
    /// S(Ω) = k A Ω_c² / (Ω² (Ω² + Ω_c²)) cm²/(rad/m), k = 0.25, Ω_c = 0.8245 rad/m, A in
    /// cm²·rad/m.
    Fra { a: f64 },
    /// German (DB) vertical profile: S(Ω) = A Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²)) m²/(rad/m),
    /// Ω_c = 0.8246, Ω_r = 0.0206 rad/m, A in m·rad.
    German { a: f64 },
}

/// ISO 8608 classes A–H: G_d(n₀) at the class's geometric mean (m³), waviness 2.
pub const ISO_CLASSES: [(char, f64); 8] = [
    ('A', 16e-6),
    ('B', 64e-6),
    ('C', 256e-6),
    ('D', 1024e-6),
    ('E', 4096e-6),
    ('F', 16384e-6),
    ('G', 65536e-6),
    ('H', 262144e-6),
];

/// FRA classes 1–6: A_v (cm²·rad/m).
pub const FRA_CLASSES: [f64; 6] = [1.2107, 1.0181, 0.6816, 0.5376, 0.2095, 0.0339];

/// German low- and high-interference spectra: A_v (m·rad).
pub const GERMAN_LOW: f64 = 4.032e-7;
pub const GERMAN_HIGH: f64 = 1.080e-6;

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

impl Spectrum {
    /// The spectrum of a named class ("ISO-C", "FRA-4", "German-low", …), case-insensitive.
    pub fn named(name: &str) -> Option<Spectrum> {
        let l = name.to_ascii_lowercase();
        if let Some(c) = l.strip_prefix("iso-") {
            let mut chars = c.chars();
            let (Some(ch), None) = (chars.next(), chars.next()) else {
                return None;
            };
            let (_, gd) = ISO_CLASSES
                .iter()
                .find(|(k, _)| k.to_ascii_lowercase() == ch)?;
            return Some(Spectrum::Iso8608 {
                gd_n0: *gd,
                waviness: 2.0,
            });
        }
        if let Some(c) = l.strip_prefix("fra-") {
            let k: usize = c.parse().ok()?;
            return (1..=6).contains(&k).then(|| Spectrum::Fra {
                a: FRA_CLASSES[k - 1],
            });
        }
        match l.as_str() {
            "german-low" => Some(Spectrum::German { a: GERMAN_LOW }),
            "german-high" => Some(Spectrum::German { a: GERMAN_HIGH }),
            _ => None,
        }
    }

    /// The names [`Spectrum::named`] knows.
    pub const NAMES: &'static str = "ISO-A … ISO-H, FRA-1 … FRA-6, German-low, German-high";

    /// G(n), one-sided, m²/(cycle/m).
    pub fn psd(&self, n: f64) -> f64 {
        match *self {
            Spectrum::Iso8608 { gd_n0, waviness } => gd_n0 * (n / 0.1).powf(-waviness),
            Spectrum::Fra { a } => {
                // cm²/(rad/m) → m²/(cycle/m): × 10⁻⁴ × 2π (dΩ = 2π dn).
                let (w, wc) = (TWO_PI * n, 0.8245);
                let s = 0.25 * a * wc * wc / (w * w * (w * w + wc * wc));
                s * 1e-4 * TWO_PI
            }
            Spectrum::German { a } => {
                let (w, wc, wr) = (TWO_PI * n, 0.8246, 0.0206);
                let s = a * wc * wc / ((w * w + wr * wr) * (w * w + wc * wc));
                s * TWO_PI
            }
        }
    }

    /// The default band [n_min, n_max] (cycles/m): ISO 8608's classification range
    /// (0.011–2.83), the FRA's wavelengths 1.524–304.8 m (5–1000 ft), and wavelengths
    /// 1–80 m for the German spectra.
    pub fn default_band(&self) -> [f64; 2] {
        match self {
            Spectrum::Iso8608 { .. } => [0.011, 2.83],
            Spectrum::Fra { .. } => [1.0 / 304.8, 1.0 / 1.524],
            Spectrum::German { .. } => [1.0 / 80.0, 1.0],
        }
    }
}

/// Whether the rail lines of a two-line structure share one profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RailProfiles {
    Identical,
    Independent,
}

/// A random irregularity profile's definition (the seed comes per scenario); built by
/// [`Roughness::new`], which prepares its bins once.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Roughness {
    pub spectrum: Spectrum,
    /// [n_min, n_max], cycles/m.
    pub band: [f64; 2],
    /// N, the cosines of the sum.
    pub cosines: usize,
    /// The contact patch's length a (m; 0: a point contact).
    pub patch: f64,
    pub rails: RailProfiles,
    /// The length over which the profile fades in from x = 0 (m).
    pub fade_in: f64,
    /// The bins of the band, shared by every scenario (prepared once per sweep and never
    /// freed, as a profile file is).
    #[serde(skip)]
    pub bins: &'static Bins,
}

/// The N bins of a random profile's band, logarithmically spaced: each bin's power ∫ G dn
/// and the cumulative power at its panels' nodes, from which a uniform draw places the
/// bin's frequency with a density proportional to G. They depend on the spectrum, the band
/// and N only, not on the seed.
#[derive(Debug, PartialEq)]
pub struct Bins {
    /// Per bin, its first entry in `nodes` and `cumulative` (its panels + 1 entries).
    first: Vec<usize>,
    nodes: Vec<f64>,
    cumulative: Vec<f64>,
}

/// A measured profile: r at x0 + i·dx.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FileProfile {
    pub x0: f64,
    pub dx: f64,
    pub r: Vec<f64>,
}

/// The sweep's track.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Track {
    Smooth,
    Bump(Bump),
    Sinusoid(Sinusoid),
    Rough(Roughness),
    /// Read once per sweep and shared (never freed: a sweep file is read once per process).
    File(&'static FileProfile),
}

/// Nodes per wavelength of the shortest cosine (random profiles) or of the sinusoid, and per
/// bump: the Hermite interpolation's error is below h⁴κ⁴/384 of a component's amplitude
/// (κ = 2π/λ): 2·10⁻⁷ at 64 nodes per wavelength, 4·10⁻⁶ at 32.
pub const NODES_PER_WAVELENGTH: f64 = 32.0;
const NODES_PER_BUMP: f64 = 64.0;
const NODES_PER_SINE: f64 = 64.0;
/// The most memory one scenario's profile table may take (bytes): beyond it a sweep is
/// refused when it is read (`track.band`), since every worker thread, and every scenario
/// of a GPU chunk, holds a table. 64 MiB is 4.2 × 10⁶ nodes of one rail line: 46 km of
/// path at ISO 8608's default n_max of 2.83 cycles/m.
pub const MAX_TABLE_BYTES: f64 = 64.0 * 1024.0 * 1024.0;

/// r and r′ at equally spaced nodes, per rail line (line-major, [r, r′] per node).
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileTable {
    pub x0: f64,
    pub h: f64,
    pub nodes: usize,
    pub lines: usize,
    pub data: Vec<f64>,
}

/// An elevation r(x) and its slope r′(x) at a wheel on rail line `line`.
pub trait Elevation: Sync {
    fn at(&self, x: f64, line: usize) -> (f64, f64);
}

/// A scenario's track as the steppers hold it: its table, or None where it is smooth
/// (r = r′ = 0, as a table's outside its path).
impl Elevation for Option<&ProfileTable> {
    #[inline(always)]
    fn at(&self, x: f64, line: usize) -> (f64, f64) {
        match self {
            Some(t) => t.at(x, line),
            None => (0.0, 0.0),
        }
    }
}

impl Elevation for ProfileTable {
    #[inline(always)]
    fn at(&self, x: f64, line: usize) -> (f64, f64) {
        let t = (x - self.x0) / self.h;
        let last = (self.nodes - 1) as f64;
        if !(t >= 0.0 && t <= last) {
            return (0.0, 0.0);
        }
        let i = (t as usize).min(self.nodes - 2);
        let u = t - i as f64;
        let b = (line.min(self.lines - 1) * self.nodes + i) * 2;
        let d = &self.data[b..b + 4];
        hermite(d[0], d[1], d[2], d[3], self.h, u)
    }
}

/// The cubic Hermite interpolant of (r0, s0) and (r1, s1) over one interval of length h, at
/// u ∈ [0, 1]: the value and the slope.
#[inline(always)]
pub fn hermite(r0: f64, s0: f64, r1: f64, s1: f64, h: f64, u: f64) -> (f64, f64) {
    let (u2, u3) = (u * u, u * u * u);
    let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
    let h10 = u3 - 2.0 * u2 + u;
    let h01 = -2.0 * u3 + 3.0 * u2;
    let h11 = u3 - u2;
    let d00 = 6.0 * u2 - 6.0 * u;
    let d10 = 3.0 * u2 - 4.0 * u + 1.0;
    let d11 = 3.0 * u2 - 2.0 * u;
    let r = h00 * r0 + h10 * h * s0 + h01 * r1 + h11 * h * s1;
    let s = (d00 * (r0 - r1)) / h + d10 * s0 + d11 * s1;
    (r, s)
}

/// The cosines of one random profile on one rail line: r(x) = Σ a_k cos(κ_k x + θ_k).
#[derive(Debug, Clone, PartialEq)]
pub struct Cosines {
    pub amplitude: Vec<f64>,
    /// κ_k = 2π n_k (rad/m).
    pub wavenumber: Vec<f64>,
    pub phase: Vec<f64>,
}

/// Two uniform draws on [0, 1) per cosine of `seed` on rail `stream`: its phase's and its
/// frequency's place in its bin, in that order (the k-th pair does not depend on how many
/// are drawn).
pub fn draws(seed: u64, stream: u64, count: usize) -> Vec<[f64; 2]> {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(b"vbisweep");
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(stream);
    let mut unit = || (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    (0..count).map(|_| [unit(), unit()]).collect()
}

/// The widest ratio b/a of the panels over which a bin's power is integrated (Simpson's rule
/// on each) and its frequency's density tabulated: on the steepest spectrum here (n⁻⁴,
/// FRA's upper band) a panel's relative error is then below 10⁻¹², whatever the bins.
const PANEL_RATIO: f64 = 1.0015;
/// The fewest panels of a bin.
const MIN_PANELS: usize = 16;

impl Bins {
    /// The bins of `spectrum` over `band` (cycles/m), `count` of them: bin k spans
    /// [n_min ρᵏ, n_min ρᵏ⁺¹], ρ = (n_max/n_min)^(1/N); its power by Simpson's rule on
    /// log-spaced panels no wider than [`PANEL_RATIO`].
    pub fn new(spectrum: &Spectrum, band: [f64; 2], count: usize) -> Bins {
        let [lo, hi] = band;
        let edge = |i: usize| {
            if i == count {
                hi
            } else {
                lo * (hi / lo).powf(i as f64 / count as f64)
            }
        };
        let mut bins = Bins {
            first: Vec::with_capacity(count + 1),
            nodes: Vec::new(),
            cumulative: Vec::new(),
        };
        let g = |x: f64| spectrum.psd(x);
        for k in 0..count {
            let (a, b) = (edge(k), edge(k + 1));
            let panels = ((b / a).ln() / PANEL_RATIO.ln())
                .ceil()
                .max(MIN_PANELS as f64) as usize;
            let node = |j: usize| {
                if j == panels {
                    b
                } else {
                    a * (b / a).powf(j as f64 / panels as f64)
                }
            };
            bins.first.push(bins.nodes.len());
            let (mut x0, mut g0, mut sum) = (a, g(a), 0.0);
            bins.nodes.push(a);
            bins.cumulative.push(0.0);
            for j in 1..=panels {
                let x1 = node(j);
                let g1 = g(x1);
                sum += (x1 - x0) / 6.0 * (g0 + 4.0 * g(0.5 * (x0 + x1)) + g1);
                bins.nodes.push(x1);
                bins.cumulative.push(sum);
                (x0, g0) = (x1, g1);
            }
        }
        bins.first.push(bins.nodes.len());
        bins
    }

    pub fn len(&self) -> usize {
        self.first.len() - 1
    }

    /// The band's power ∫ G dn: the variance of every realisation.
    pub fn total(&self) -> f64 {
        (0..self.len())
            .map(|k| self.cumulative[self.first[k + 1] - 1])
            .sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bin k's edges.
    pub fn edges(&self, k: usize) -> (f64, f64) {
        (self.nodes[self.first[k]], self.nodes[self.first[k + 1] - 1])
    }

    /// Bin k's power ∫ G dn, and the frequency at which the integral from its lower edge
    /// reaches the share `u` of it (linear within a panel: the density is piecewise
    /// constant there); the bin's middle where it has no power.
    pub fn place(&self, k: usize, u: f64) -> (f64, f64) {
        let nodes = &self.nodes[self.first[k]..self.first[k + 1]];
        let cumulative = &self.cumulative[self.first[k]..self.first[k + 1]];
        let total = cumulative[cumulative.len() - 1];
        if total.is_nan() || total <= 0.0 {
            return (0.0, 0.5 * (nodes[0] + nodes[nodes.len() - 1]));
        }
        let target = u * total;
        let j = cumulative[1..]
            .partition_point(|&c| c <= target)
            .min(nodes.len() - 2);
        let (c0, c1) = (cumulative[j], cumulative[j + 1]);
        let share = if c1 > c0 {
            (target - c0) / (c1 - c0)
        } else {
            0.5
        };
        let (x0, x1) = (nodes[j], nodes[j + 1]);
        (total, x0 + share.clamp(0.0, 1.0) * (x1 - x0))
    }
}

impl Roughness {
    /// A random profile's definition, its bins prepared (once: a sweep's scenarios share
    /// them).
    pub fn new(
        spectrum: Spectrum,
        band: [f64; 2],
        cosines: usize,
        patch: f64,
        rails: RailProfiles,
        fade_in: f64,
    ) -> Roughness {
        Roughness {
            spectrum,
            band,
            cosines,
            patch,
            rails,
            fade_in,
            bins: Box::leak(Box::new(Bins::new(&spectrum, band, cosines))),
        }
    }

    /// The cosines of seed `seed` on rail line `line`.
    pub fn cosines(&self, seed: u64, line: usize) -> Cosines {
        let n = self.cosines;
        let stream = match self.rails {
            RailProfiles::Identical => 0,
            RailProfiles::Independent => line as u64,
        };
        let draws = draws(seed, stream, n);
        let mut amplitude = Vec::with_capacity(n);
        let mut wavenumber = Vec::with_capacity(n);
        let mut phase = Vec::with_capacity(n);
        for (k, [u_phase, u_place]) in draws.into_iter().enumerate() {
            let (power, nk) = self.bins.place(k, u_place);
            // The moving average over the patch a: gain sin(π n a) / (π n a).
            let z = std::f64::consts::PI * nk * self.patch;
            let gain = if z == 0.0 { 1.0 } else { z.sin() / z };
            amplitude.push((2.0 * power).sqrt() * gain);
            wavenumber.push(TWO_PI * nk);
            phase.push(TWO_PI * u_phase);
        }
        Cosines {
            amplitude,
            wavenumber,
            phase,
        }
    }

    /// The raised-cosine fade-in w(x) and w′(x).
    fn fade(&self, x: f64) -> (f64, f64) {
        if x <= 0.0 {
            (0.0, 0.0)
        } else if x >= self.fade_in {
            (1.0, 0.0)
        } else {
            let a = std::f64::consts::PI / self.fade_in;
            (0.5 * (1.0 - (a * x).cos()), 0.5 * a * (a * x).sin())
        }
    }
}

/// A random profile evaluated in place, cosine by cosine (the table's reference, and the
/// alternative to the table that `bench --case rough` measures).
pub struct CosineSum {
    pub roughness: Roughness,
    pub lines: Vec<Cosines>,
}

impl CosineSum {
    pub fn new(roughness: &Roughness, seed: u64, lines: usize) -> CosineSum {
        CosineSum {
            roughness: *roughness,
            lines: (0..lines).map(|l| roughness.cosines(seed, l)).collect(),
        }
    }
}

impl Elevation for CosineSum {
    fn at(&self, x: f64, line: usize) -> (f64, f64) {
        let c = &self.lines[line.min(self.lines.len() - 1)];
        let (mut r, mut s) = (0.0, 0.0);
        for k in 0..c.amplitude.len() {
            let (sn, cs) = (c.wavenumber[k] * x + c.phase[k]).sin_cos();
            r += c.amplitude[k] * cs;
            s -= c.amplitude[k] * c.wavenumber[k] * sn;
        }
        let (w, dw) = self.roughness.fade(x);
        (w * r, dw * r + w * s)
    }
}

/// Where a table's nodes lie: the first node, their spacing, nodes per line, lines.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Layout {
    x0: f64,
    h: f64,
    nodes: usize,
    lines: usize,
}

impl Track {
    /// The nodes of the profile's table for wheels reaching at most `x_end` on `lines` rail
    /// lines (one place for both [`Track::table`] and [`Track::table_reals`]); None where
    /// the track is smooth there.
    fn layout(&self, x_end: f64, lines: usize) -> Option<Layout> {
        let one = |x0: f64, h: f64, nodes: usize| Layout {
            x0,
            h,
            nodes,
            lines: 1,
        };
        match *self {
            Track::Smooth => None,
            Track::Bump(b) => Some(one(
                b.start,
                b.length / NODES_PER_BUMP,
                NODES_PER_BUMP as usize + 1,
            )),
            Track::Sinusoid(s) => {
                let h = s.wavelength / NODES_PER_SINE;
                Some(one(s.start, h, node_count(s.start, x_end, h)?))
            }
            Track::Rough(r) => {
                let h = 1.0 / (NODES_PER_WAVELENGTH * r.band[1]);
                Some(Layout {
                    lines: match r.rails {
                        RailProfiles::Identical => 1,
                        RailProfiles::Independent => lines.max(1),
                    },
                    ..one(0.0, h, node_count(0.0, x_end, h)?)
                })
            }
            Track::File(f) => Some(one(f.x0, f.dx, f.r.len())),
        }
    }

    /// The profile's table for wheels reaching at most `x_end`, on `lines` rail lines; None
    /// where the track is smooth there.
    pub fn table(&self, seed: u64, x_end: f64, lines: usize) -> Option<ProfileTable> {
        let at = self.layout(x_end, lines)?;
        Some(match *self {
            Track::Smooth => return None,
            Track::Bump(b) => tabulate(at, |x| {
                let a = TWO_PI * (x - b.start) / b.length;
                (
                    0.5 * b.height * (1.0 - a.cos()),
                    0.5 * b.height * a.sin() * TWO_PI / b.length,
                )
            }),
            Track::Sinusoid(s) => {
                let k = TWO_PI / s.wavelength;
                tabulate(at, |x| {
                    let a = k * (x - s.start);
                    (s.amplitude * a.sin(), s.amplitude * k * a.cos())
                })
            }
            Track::Rough(r) => rough_table(&r, seed, at),
            Track::File(f) => {
                let nodes = f.r.len();
                let slope = |i: usize| {
                    let (a, b) = (i.saturating_sub(1), (i + 1).min(nodes - 1));
                    (f.r[b] - f.r[a]) / ((b - a) as f64 * f.dx)
                };
                let data = (0..nodes).flat_map(|i| [f.r[i], slope(i)]).collect();
                ProfileTable {
                    x0: at.x0,
                    h: at.h,
                    nodes,
                    lines: 1,
                    data,
                }
            }
        })
    }

    pub fn is_smooth(&self) -> bool {
        matches!(self, Track::Smooth)
    }

    /// The bytes of [`Track::table`]'s data for wheels reaching at most `x_end`, in floating
    /// point (a bound to check before any table is sized: it may exceed what one could hold).
    pub fn table_bytes(&self, x_end: f64, lines: usize) -> f64 {
        let nodes = |x0: f64, h: f64| ((x_end - x0) / h).max(0.0) + 3.0;
        match *self {
            Track::Rough(r) => {
                let lines = match r.rails {
                    RailProfiles::Identical => 1,
                    RailProfiles::Independent => lines.max(1),
                };
                16.0 * lines as f64 * nodes(0.0, 1.0 / (NODES_PER_WAVELENGTH * r.band[1]))
            }
            Track::Sinusoid(s) => 16.0 * nodes(s.start, s.wavelength / NODES_PER_SINE),
            _ => 8.0 * self.table_reals(x_end, lines) as f64,
        }
    }

    /// The reals of [`Track::table`]'s data, without building it.
    pub fn table_reals(&self, x_end: f64, lines: usize) -> usize {
        self.layout(x_end, lines)
            .map_or(0, |at| 2 * at.nodes * at.lines)
    }
}

/// Nodes from `x0` to past `x_end` (two spare intervals for rounding); None if none.
fn node_count(x0: f64, x_end: f64, h: f64) -> Option<usize> {
    if x_end.partial_cmp(&x0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    Some(((x_end - x0) / h).ceil() as usize + 3)
}

/// A one-line table of a profile known in closed form, f(x) = (r, r′).
fn tabulate(at: Layout, f: impl Fn(f64) -> (f64, f64)) -> ProfileTable {
    let data = (0..at.nodes)
        .flat_map(|i| {
            let (r, s) = f(at.x0 + i as f64 * at.h);
            [r, s]
        })
        .collect();
    ProfileTable {
        x0: at.x0,
        h: at.h,
        nodes: at.nodes,
        lines: 1,
        data,
    }
}

/// The table of a random profile, node by node: each cosine is advanced from node to node
/// by a rotation (one complex product instead of a cosine and a sine), restarted exactly
/// every 256 nodes so that rounding cannot accumulate. The cosines are the inner loop: their
/// rotations are independent of each other, so they pipeline (a node-major loop would wait
/// on each rotation's latency).
fn rough_table(r: &Roughness, seed: u64, at: Layout) -> ProfileTable {
    let (h, nodes, lines) = (at.h, at.nodes, at.lines);
    let mut data = vec![0.0; 2 * nodes * lines];
    for l in 0..lines {
        let c = r.cosines(seed, l);
        let n = c.amplitude.len();
        let out = &mut data[2 * nodes * l..2 * nodes * (l + 1)];
        let (rot_s, rot_c): (Vec<f64>, Vec<f64>) =
            c.wavenumber.iter().map(|&kw| (kw * h).sin_cos()).unzip();
        let slope_amp: Vec<f64> = (0..n).map(|k| c.amplitude[k] * c.wavenumber[k]).collect();
        let (mut zs, mut zc) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..nodes {
            if i % 256 == 0 {
                for k in 0..n {
                    (zs[k], zc[k]) = (c.wavenumber[k] * (i as f64 * h) + c.phase[k]).sin_cos();
                }
            }
            let (mut value, mut slope) = (0.0, 0.0);
            for k in 0..n {
                value += c.amplitude[k] * zc[k];
                slope -= slope_amp[k] * zs[k];
                (zc[k], zs[k]) = (
                    zc[k] * rot_c[k] - zs[k] * rot_s[k],
                    zs[k] * rot_c[k] + zc[k] * rot_s[k],
                );
            }
            let (w, dw) = r.fade(i as f64 * h);
            out[2 * i] = w * value;
            out[2 * i + 1] = dw * value + w * slope;
        }
    }
    ProfileTable {
        x0: at.x0,
        h,
        nodes,
        lines,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iso_c(cosines: usize) -> Roughness {
        Roughness::new(
            Spectrum::named("ISO-C").unwrap(),
            [0.011, 2.83],
            cosines,
            0.0,
            RailProfiles::Independent,
            0.5,
        )
    }

    #[test]
    fn the_table_follows_the_cosine_sum_within_the_hermite_bound() {
        let r = iso_c(64);
        let table = Track::Rough(r).table(7, 30.0, 2).unwrap();
        let direct = CosineSum::new(&r, 7, 2);
        // The bound h⁴/384 · max|(w r)⁗|: past the fade-in κ⁴ ΣA (κ the shortest cosine's);
        // inside it, by the product rule with |w⁽ᵏ⁾| ≤ aᵏ/2 (a = π/ℓ): Σ C(4,k) aᵏ/2 κ⁴⁻ᵏ ΣA.
        let h = table.h;
        let k = TWO_PI * r.band[1];
        let a = std::f64::consts::PI / r.fade_in;
        let sum: f64 = direct.lines[0].amplitude.iter().sum();
        let outside = h.powi(4) / 384.0 * k.powi(4) * sum;
        let fade = k.powi(4)
            + 0.5 * (4.0 * a * k.powi(3) + 6.0 * a * a * k * k + 4.0 * a.powi(3) * k + a.powi(4));
        let inside = h.powi(4) / 384.0 * fade * sum;
        let mut worst: f64 = 0.0;
        for i in 0..3000 {
            let x = i as f64 * 0.01 + 0.003;
            // An interval that reaches into the fade-in takes its bound.
            let bound = if x < r.fade_in + h { inside } else { outside };
            for line in 0..2 {
                let (a, b) = (table.at(x, line), direct.at(x, line));
                let e = (a.0 - b.0).abs();
                assert!(e < bound, "x = {x}: {e} vs {bound}");
                worst = worst.max(e);
            }
        }
        assert!(worst > 0.0);
        // The lines are independent, and before x = 0 the track is level.
        assert!((table.at(10.0, 0).0 - table.at(10.0, 1).0).abs() > 1e-6);
        assert_eq!(table.at(-0.1, 0), (0.0, 0.0));
    }

    #[test]
    fn draws_depend_on_seed_and_stream_only() {
        assert_eq!(draws(3, 1, 10), draws(3, 1, 10));
        assert_ne!(draws(3, 1, 10), draws(4, 1, 10));
        assert_ne!(draws(3, 0, 10), draws(3, 1, 10));
        // The first k pairs do not depend on how many are drawn.
        assert_eq!(draws(3, 0, 5)[..], draws(3, 0, 10)[..5]);
        assert!(
            draws(9, 0, 1000)
                .iter()
                .flatten()
                .all(|&u| (0.0..1.0).contains(&u))
        );
    }

    #[test]
    fn each_bin_carries_the_integral_of_its_spectrum() {
        // ISO 8608 with waviness w: ∫ G = G_d n₀^w (a^(1−w) − b^(1−w)) / (w − 1), in closed
        // form; the bins are contiguous, log-spaced and tile the band.
        let r = iso_c(256);
        let closed = |a: f64, b: f64| 256e-6 * 0.01 * (1.0 / a - 1.0 / b);
        let mut previous = r.band[0];
        assert_eq!(r.bins.len(), r.cosines);
        for k in 0..r.cosines {
            let (a, b) = r.bins.edges(k);
            assert_eq!(a, previous);
            previous = b;
            for u in [0.0, 0.3, 0.999] {
                let (power, n) = r.bins.place(k, u);
                assert!((power / closed(a, b) - 1.0).abs() < 1e-9, "bin {k}");
                // The frequency's share of the bin's power is u.
                assert!((closed(a, n) / power - u).abs() < 1e-3, "bin {k}, u {u}");
            }
        }
        assert_eq!(previous, r.band[1]);
        let c = r.cosines(5, 0);
        let variance: f64 = c.amplitude.iter().map(|a| a * a / 2.0).sum();
        let whole = closed(r.band[0], r.band[1]);
        assert!((variance / whole - 1.0).abs() < 1e-9);
    }

    #[test]
    fn hermite_reproduces_a_cubic() {
        let f = |x: f64| (x * x * x - 2.0 * x + 1.0, 3.0 * x * x - 2.0);
        let (a, b) = (f(0.5), f(0.8));
        let (r, s) = hermite(a.0, a.1, b.0, b.1, 0.3, 0.4);
        let e = f(0.5 + 0.4 * 0.3);
        assert!((r - e.0).abs() < 1e-14 && (s - e.1).abs() < 1e-13);
    }
}
