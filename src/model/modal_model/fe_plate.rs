//! Structure model 3: the paper's 3-D structure, a multi-span plate with rails, by finite
//! elements.
//!
//! * **Plate**: flat shell = Kirchhoff bending + bilinear membrane on a rectangular mesh.
//!   Bending uses the Bogner–Fox–Schmit (BFS) rectangle: w is the tensor product of cubic
//!   Hermite polynomials in x and y, with nodal w, ∂w/∂x, ∂w/∂y, ∂²w/∂x∂y. It is conforming
//!   (C¹), Kirchhoff (no transverse shear, so nothing to lock at the paper's h/L ≈ 1/285)
//!   and converges as h⁴ in frequency; and along every mesh line y = const its w is
//!   *exactly* the cubic Hermite interpolation of the nodal w and ∂w/∂x, the representation
//!   the steppers already use, so the rail lines' mode shapes pass to them without loss.
//!   (DKQ or MITC4 would also not lock, but neither has that property, and both need the
//!   mesh's shear or Kirchhoff constraints at the element's edges; BFS needs only the
//!   rectangles the paper's structure is made of.) The membrane is the bilinear Q4 (u, v).
//! * **Offset reference surface**: the nodes lie on the reference surface, `offset` above
//!   the plate's mid-surface (the paper's shell offset ratio × thickness). The mid-surface
//!   strain is ε₀ + e κ (κ = w,xx, w,yy, 2 w,xy), so membrane and bending couple exactly as
//!   an offset shell does; its in-plane inertia moves with u₀ + e w,x, v₀ + e w,y.
//! * **Rails**: 3-D Euler–Bernoulli beams on mesh lines y = const at the reference surface,
//!   sharing the plate's nodes: axial (u, linear), vertical bending (w, ∂w/∂x), lateral
//!   bending (v and a drilling rotation θz, which only rail nodes carry) and St Venant
//!   torsion (θx = ∂w/∂y, interpolated by its nodal value and ∂²w/∂x∂y).
//! * **Supports**: pinned lines across the width at the span ends (w, v and ∂w/∂y along the
//!   line fixed; rotations about the line free). The longitudinal translation u is fixed
//!   on the first line only by default (one fixed bearing, rollers elsewhere), or on every
//!   line; see [`Longitudinal`].
//! * **Springs and point masses** at any (x, y), through the bending shape functions of
//!   the element that holds the point (exact at nodes).
//!
//! Consistent mass, 4 × 4 Gauss quadrature (exact for every product here), assembled
//! sparse, and the lowest modes by the shift-invert Lanczos of [`super::eigen`].
//! Rotary inertia of the plate about its own mid-surface (ρ h³/12) is neglected, as
//! Kirchhoff plate theory and the Lévy solutions it is tested against neglect it.

use super::eigen::{EigenError, LanczosParams, SymmetricSparse, lowest_modes};
use super::{FeError, HermiteShapes, ModalModel, ModeShapes, line_kind};

/// DOFs per node: u, v, w, ∂w/∂x, ∂w/∂y, ∂²w/∂x∂y, θz.
pub const NODE_DOFS: usize = 7;
const U: usize = 0;
const V: usize = 1;
const W: usize = 2;
const WX: usize = 3;
const WY: usize = 4;
const WXY: usize = 5;
const RZ: usize = 6;

/// Isotropic plate material and thickness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateSection {
    pub e: f64,
    pub nu: f64,
    pub thickness: f64,
    pub density: f64,
}

/// One rail, on the line y (m from the plate's centreline).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailSection {
    pub y: f64,
    pub e: f64,
    /// Shear modulus G (Pa).
    pub g: f64,
    pub area: f64,
    /// Second moment for vertical bending (m⁴).
    pub inertia: f64,
    /// Second moment for lateral bending (m⁴).
    pub lateral_inertia: f64,
    /// St Venant torsion constant J (m⁴).
    pub torsion_constant: f64,
    pub density: f64,
}

/// Which support lines fix the longitudinal translation u (at the reference surface).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Longitudinal {
    /// The first line only: a fixed bearing and rollers, the plate free to stretch.
    FirstSupport,
    /// Every line: each span's reference surface cannot change length (arching action).
    EverySupport,
}

/// A multi-span plate with rails.
#[derive(Debug, Clone, PartialEq)]
pub struct FePlate {
    pub spans: Vec<f64>,
    pub width: f64,
    /// Elements per span along x.
    pub per_span: usize,
    /// Elements across the width (distributed over the strips between mesh lines).
    pub across: usize,
    pub plate: PlateSection,
    /// Reference surface above the plate's mid-surface (m).
    pub offset: f64,
    pub rails: Vec<RailSection>,
    /// The lines y the wheels run on: the modal model's rail lines.
    pub wheel_lines: Vec<f64>,
    /// Grounded vertical springs (x, y, k).
    pub springs: Vec<(f64, f64, f64)>,
    /// Point masses (x, y, m), vertical inertia.
    pub masses: Vec<(f64, f64, f64)>,
    pub longitudinal: Longitudinal,
    /// The bridge state: modulus and damage factors on the plate's and rails' stiffness.
    pub stiffness_factor: super::StiffnessFactor,
}

/// The mesh: node lines in x and y, node (i, j) = i · ys.len() + j.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
}

impl Mesh {
    pub fn node(&self, i: usize, j: usize) -> usize {
        i * self.ys.len() + j
    }
    pub fn nodes(&self) -> usize {
        self.xs.len() * self.ys.len()
    }
    /// Index of the line in `lines` at `v` (within a tolerance).
    fn line(lines: &[f64], v: f64) -> Option<usize> {
        let tol = 1e-9 * (lines[lines.len() - 1] - lines[0]).abs().max(1e-300);
        lines.iter().position(|&l| (l - v).abs() <= tol)
    }
    /// The element (i, j) holding (x, y) and the local coordinates (s, t) ∈ [0, 1]².
    fn locate(&self, x: f64, y: f64) -> (usize, usize, f64, f64) {
        let find = |lines: &[f64], v: f64| {
            let e = lines
                .partition_point(|&l| l <= v)
                .saturating_sub(1)
                .min(lines.len() - 2);
            (
                e,
                ((v - lines[e]) / (lines[e + 1] - lines[e])).clamp(0.0, 1.0),
            )
        };
        let (i, s) = find(&self.xs, x);
        let (j, t) = find(&self.ys, y);
        (i, j, s, t)
    }
}

/// The assembled model: matrices over the free DOFs, and the map from global DOFs.
pub struct Assembled {
    pub mesh: Mesh,
    /// Global DOF (node · NODE_DOFS + component) → free index, None where fixed.
    pub free: Vec<Option<usize>>,
    pub stiffness: SymmetricSparse,
    pub mass: SymmetricSparse,
}

/// Cubic Hermite functions on an element of length h at s ∈ [0, 1]:
/// (values, d/dx, d²/dx²), ordered (value at 0, slope at 0, value at 1, slope at 1).
fn hermite(s: f64, h: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let (s2, s3) = (s * s, s * s * s);
    let n = [
        1.0 - 3.0 * s2 + 2.0 * s3,
        h * (s - 2.0 * s2 + s3),
        3.0 * s2 - 2.0 * s3,
        h * (s3 - s2),
    ];
    let d = [
        (-6.0 * s + 6.0 * s2) / h,
        1.0 - 4.0 * s + 3.0 * s2,
        (6.0 * s - 6.0 * s2) / h,
        3.0 * s2 - 2.0 * s,
    ];
    let dd = [
        (-6.0 + 12.0 * s) / (h * h),
        (-4.0 + 6.0 * s) / h,
        (6.0 - 12.0 * s) / (h * h),
        (6.0 * s - 2.0) / h,
    ];
    (n, d, dd)
}

/// 4-point Gauss–Legendre on [0, 1]: (points, weights).
const GAUSS: ([f64; 4], [f64; 4]) = {
    let a = 0.339_981_043_584_856_3;
    let b = 0.861_136_311_594_052_6;
    let wa = 0.652_145_154_862_546_2;
    let wb = 0.347_854_845_137_453_8;
    (
        [0.5 - 0.5 * b, 0.5 - 0.5 * a, 0.5 + 0.5 * a, 0.5 + 0.5 * b],
        [0.5 * wb, 0.5 * wa, 0.5 * wa, 0.5 * wb],
    )
};

/// Bending shape functions of the BFS rectangle (hx × hy) at (s, t): value and the
/// derivatives x, y, xx, yy, xy, for the 16 DOFs ordered corner (ix, iy) ∈
/// {(0,0),(1,0),(0,1),(1,1)} × (w, w,x, w,y, w,xy).
struct BfsPoint {
    n: [f64; 16],
    nx: [f64; 16],
    ny: [f64; 16],
    nxx: [f64; 16],
    nyy: [f64; 16],
    nxy: [f64; 16],
}

const CORNERS: [(usize, usize); 4] = [(0, 0), (1, 0), (0, 1), (1, 1)];

fn bfs(s: f64, t: f64, hx: f64, hy: f64) -> BfsPoint {
    let (fx, dx, ddx) = hermite(s, hx);
    let (fy, dy, ddy) = hermite(t, hy);
    let mut p = BfsPoint {
        n: [0.0; 16],
        nx: [0.0; 16],
        ny: [0.0; 16],
        nxx: [0.0; 16],
        nyy: [0.0; 16],
        nxy: [0.0; 16],
    };
    for (c, &(ix, iy)) in CORNERS.iter().enumerate() {
        // (x function, y function) index pairs of the corner's w, w,x, w,y, w,xy.
        let pairs = [
            (2 * ix, 2 * iy),
            (2 * ix + 1, 2 * iy),
            (2 * ix, 2 * iy + 1),
            (2 * ix + 1, 2 * iy + 1),
        ];
        for (k, &(a, b)) in pairs.iter().enumerate() {
            let d = 4 * c + k;
            p.n[d] = fx[a] * fy[b];
            p.nx[d] = dx[a] * fy[b];
            p.ny[d] = fx[a] * dy[b];
            p.nxx[d] = ddx[a] * fy[b];
            p.nyy[d] = fx[a] * ddy[b];
            p.nxy[d] = dx[a] * dy[b];
        }
    }
    p
}

/// Adds a dense element matrix to the entries, through the element's global DOFs.
fn scatter(
    entries: &mut Vec<(usize, usize, f64)>,
    free: &[Option<usize>],
    dofs: &[usize],
    ke: &[f64],
) {
    let n = dofs.len();
    for a in 0..n {
        let Some(ra) = free[dofs[a]] else { continue };
        for b in 0..n {
            let Some(cb) = free[dofs[b]] else { continue };
            let v = ke[a * n + b];
            if v != 0.0 {
                entries.push((ra, cb, v));
            }
        }
    }
}

impl FePlate {
    pub fn length(&self) -> f64 {
        self.spans.iter().sum()
    }

    /// Span boundaries: 0, l1, l1 + l2, …
    pub fn span_ends(&self) -> Vec<f64> {
        super::span_ends(&self.spans)
    }

    /// Uniform elements in each span; across the width, mesh lines at both edges, every rail
    /// and every wheel line, and `across` elements shared among the strips between them in
    /// proportion to their widths (at least one each).
    pub fn mesh(&self) -> Mesh {
        let ends = self.span_ends();
        let mut xs = Vec::new();
        for (j, l) in self.spans.iter().enumerate() {
            for e in 0..self.per_span {
                xs.push(ends[j] + l * e as f64 / self.per_span as f64);
            }
        }
        xs.push(self.length());
        let half = 0.5 * self.width;
        let mut fixed: Vec<f64> = vec![-half, half];
        fixed.extend(self.rails.iter().map(|r| r.y));
        fixed.extend(self.wheel_lines.iter().copied());
        fixed.sort_by(f64::total_cmp);
        fixed.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * self.width);
        let mut ys = vec![fixed[0]];
        for w in fixed.windows(2) {
            let strip = w[1] - w[0];
            let count = ((self.across as f64 * strip / self.width).round() as usize).max(1);
            for k in 1..=count {
                ys.push(w[0] + strip * k as f64 / count as f64);
            }
        }
        Mesh { xs, ys }
    }

    /// Assembles K and M over the free DOFs.
    pub fn assemble(&self) -> Result<Assembled, FeError> {
        self.assemble_with(true)
    }

    /// K and M with no support restraints (only the drilling rotations off the rails are
    /// removed): the free element assembly, for patch tests.
    pub fn assemble_unsupported(&self) -> Result<Assembled, FeError> {
        self.assemble_with(false)
    }

    fn assemble_with(&self, supported: bool) -> Result<Assembled, FeError> {
        let mesh = self.mesh();
        let (nx, ny) = (mesh.xs.len(), mesh.ys.len());
        let total = mesh.nodes() * NODE_DOFS;
        let rail_lines: Vec<usize> = self
            .rails
            .iter()
            .filter_map(|r| Mesh::line(&mesh.ys, r.y))
            .collect();
        // Fixed DOFs: θz off the rails; the supports.
        let mut fixed = vec![false; total];
        for i in 0..nx {
            for j in 0..ny {
                if !rail_lines.contains(&j) {
                    fixed[mesh.node(i, j) * NODE_DOFS + RZ] = true;
                }
            }
        }
        let ends = if supported { self.span_ends() } else { vec![] };
        for (k, &xs) in ends.iter().enumerate() {
            let i = Mesh::line(&mesh.xs, xs).expect("span ends are mesh lines");
            for j in 0..ny {
                let base = mesh.node(i, j) * NODE_DOFS;
                for d in [V, W, WY] {
                    fixed[base + d] = true;
                }
                if k == 0 || self.longitudinal == Longitudinal::EverySupport {
                    fixed[base + U] = true;
                }
            }
        }
        let mut free = vec![None; total];
        let mut count = 0;
        for (d, f) in fixed.iter().enumerate() {
            if !f {
                free[d] = Some(count);
                count += 1;
            }
        }

        let mut kk = Vec::new();
        let mut mm = Vec::new();
        self.add_plate(&mesh, &free, &mut kk, &mut mm);
        for r in &self.rails {
            let j = Mesh::line(&mesh.ys, r.y).expect("rails are mesh lines");
            add_rail(r, &mesh, j, &free, &self.stiffness_factor, &mut kk, &mut mm);
        }
        for &(x, y, k) in &self.springs {
            add_point(&mesh, &free, x, y, k, &mut kk);
        }
        for &(x, y, m) in &self.masses {
            add_point(&mesh, &free, x, y, m, &mut mm);
        }
        Ok(Assembled {
            mesh,
            free,
            stiffness: SymmetricSparse::from_entries(count, &kk).map_err(EigenError::from)?,
            mass: SymmetricSparse::from_entries(count, &mm).map_err(EigenError::from)?,
        })
    }

    fn add_plate(
        &self,
        mesh: &Mesh,
        free: &[Option<usize>],
        kk: &mut Vec<(usize, usize, f64)>,
        mm: &mut Vec<(usize, usize, f64)>,
    ) {
        let p = &self.plate;
        let q = p.e / (1.0 - p.nu * p.nu);
        let a = q * p.thickness; // membrane rigidity
        let d = q * p.thickness.powi(3) / 12.0; // bending rigidity
        let material = |f: f64| {
            [
                [f, f * p.nu, 0.0],
                [f * p.nu, f, 0.0],
                [0.0, 0.0, f * 0.5 * (1.0 - p.nu)],
            ]
        };
        let (am, dm) = (material(a), material(d));
        let e = self.offset;
        let rho_h = p.density * p.thickness;
        const N: usize = 24; // 8 membrane (u, v per corner) + 16 bending
        for i in 0..mesh.xs.len() - 1 {
            let hx = mesh.xs[i + 1] - mesh.xs[i];
            for j in 0..mesh.ys.len() - 1 {
                let hy = mesh.ys[j + 1] - mesh.ys[j];
                let mut dofs = [0usize; N];
                for (c, &(ix, iy)) in CORNERS.iter().enumerate() {
                    let base = mesh.node(i + ix, j + iy) * NODE_DOFS;
                    dofs[2 * c] = base + U;
                    dofs[2 * c + 1] = base + V;
                    for (k, comp) in [W, WX, WY, WXY].into_iter().enumerate() {
                        dofs[8 + 4 * c + k] = base + comp;
                    }
                }
                let mut ke = [0.0; N * N];
                let mut me = [0.0; N * N];
                // 4 × 4 Gauss points for everything, plus the centre, where the in-plane
                // shear term alone is evaluated (selective reduced integration: Q4's shear
                // locking in in-plane bending removed, no spurious mode on rectangles).
                let centre = (0.5, 0.5, hx * hy);
                let points = GAUSS
                    .0
                    .iter()
                    .zip(GAUSS.1)
                    .flat_map(|(gs, ws)| {
                        GAUSS
                            .0
                            .iter()
                            .zip(GAUSS.1)
                            .map(move |(gt, wt)| (*gs, *gt, ws * wt * hx * hy))
                    })
                    .map(|(s, t, w)| (s, t, w, false))
                    .chain(std::iter::once((centre.0, centre.1, centre.2, true)));
                for (gs, gt, wgt, shear_point) in points {
                    let b = bfs(gs, gt, hx, hy);
                    let lx = [1.0 - gs, gs];
                    let ly = [1.0 - gt, gt];
                    // Rows: ε_mid = ε₀ + e κ (membrane) and κ (bending).
                    let mut bm = [[0.0; N]; 3];
                    let mut bb = [[0.0; N]; 3];
                    let mut nu_ = [0.0; N];
                    let mut nv_ = [0.0; N];
                    let mut nw_ = [0.0; N];
                    for (c, &(ix, iy)) in CORNERS.iter().enumerate() {
                        let dlx = if ix == 0 { -1.0 / hx } else { 1.0 / hx };
                        let dly = if iy == 0 { -1.0 / hy } else { 1.0 / hy };
                        let (nxv, nyv) = (dlx * ly[iy], lx[ix] * dly);
                        bm[0][2 * c] = nxv;
                        bm[1][2 * c + 1] = nyv;
                        bm[2][2 * c] = nyv;
                        bm[2][2 * c + 1] = nxv;
                        nu_[2 * c] = lx[ix] * ly[iy];
                        nv_[2 * c + 1] = lx[ix] * ly[iy];
                    }
                    for k in 0..16 {
                        let col = 8 + k;
                        bb[0][col] = b.nxx[k];
                        bb[1][col] = b.nyy[k];
                        bb[2][col] = 2.0 * b.nxy[k];
                        for r in 0..3 {
                            bm[r][col] = e * bb[r][col];
                        }
                        nu_[col] = e * b.nx[k];
                        nv_[col] = e * b.ny[k];
                        nw_[col] = b.n[k];
                    }
                    // The membrane rows this point integrates: normal strains at the Gauss
                    // points, the shear strain at the centre (A has no normal–shear terms).
                    let rows: &[usize] = if shear_point { &[2] } else { &[0, 1] };
                    for r in 0..N {
                        let dbb: [f64; 3] =
                            std::array::from_fn(|s| (0..3).map(|t| dm[s][t] * bb[t][r]).sum());
                        for c in 0..N {
                            let mut kv = 0.0;
                            for &s in rows {
                                let abm: f64 = (0..3).map(|t| am[s][t] * bm[t][r]).sum();
                                kv += abm * bm[s][c];
                            }
                            if !shear_point {
                                for s in 0..3 {
                                    kv += dbb[s] * bb[s][c];
                                }
                                me[r * N + c] += wgt
                                    * rho_h
                                    * (nu_[r] * nu_[c] + nv_[r] * nv_[c] + nw_[r] * nw_[c]);
                            }
                            ke[r * N + c] += wgt * kv;
                        }
                    }
                }
                let f = self
                    .stiffness_factor
                    .at(0.5 * (mesh.xs[i] + mesh.xs[i + 1]));
                ke.iter_mut().for_each(|k| *k *= f);
                scatter(kk, free, &dofs, &ke);
                scatter(mm, free, &dofs, &me);
            }
        }
    }

    /// The first `modes` modes, with the shapes along every wheel line.
    pub fn modal_model(&self, modes: usize) -> Result<ModalModel, FeError> {
        let asm = self.assemble()?;
        let n = asm.stiffness.n;
        if modes > n {
            return Err(FeError::TooManyModes {
                requested: modes,
                available: n,
            });
        }
        let pairs = lowest_modes(&asm.stiffness, &asm.mass, modes, &LanczosParams::default())?;
        // Scale of the lowest bending eigenvalue: the bare plate strip on its longest span.
        let p = &self.plate;
        let d = p.e * p.thickness.powi(3) / (12.0 * (1.0 - p.nu * p.nu));
        let longest = self.spans.iter().cloned().fold(0.0, f64::max);
        let scale = (std::f64::consts::PI / longest).powi(4) * d / (p.density * p.thickness);
        if pairs.values[0] < 1e-6 * scale {
            return Err(FeError::Mechanism {
                omega2: pairs.values[0],
                scale,
            });
        }
        let mesh = &asm.mesh;
        let lines: Vec<usize> = self
            .wheel_lines
            .iter()
            .map(|&y| Mesh::line(&mesh.ys, y).expect("wheel lines are mesh lines"))
            .collect();
        let nxn = mesh.xs.len();
        let at = |vec: &[f64], i: usize, j: usize, comp: usize| {
            asm.free[mesh.node(i, j) * NODE_DOFS + comp].map_or(0.0, |f| vec[f])
        };
        let mut values = vec![vec![0.0; nxn * modes]; lines.len()];
        let mut slopes = vec![vec![0.0; nxn * modes]; lines.len()];
        let mut kinds = Vec::with_capacity(modes);
        for (mode, phi) in pairs.vectors.iter().enumerate() {
            // Sign: the first clearly non-zero deflection of the first line is positive.
            let line0: Vec<f64> = (0..nxn).map(|i| at(phi, i, lines[0], W)).collect();
            let peak = line0.iter().fold(0.0f64, |m, w| m.max(w.abs()));
            let first = line0
                .iter()
                .find(|w| w.abs() > 1e-3 * peak)
                .copied()
                .unwrap_or(1.0);
            let sign = if first < 0.0 { -1.0 } else { 1.0 };
            for (r, &j) in lines.iter().enumerate() {
                for i in 0..nxn {
                    values[r][i * modes + mode] = sign * at(phi, i, j, W);
                    slopes[r][i * modes + mode] = sign * at(phi, i, j, WX);
                }
            }
            let vertical: f64 = (0..mesh.nodes())
                .map(|n| at(phi, n / mesh.ys.len(), n % mesh.ys.len(), W).powi(2))
                .sum();
            let in_plane: f64 = (0..mesh.nodes())
                .map(|n| {
                    let (i, j) = (n / mesh.ys.len(), n % mesh.ys.len());
                    at(phi, i, j, U).powi(2) + at(phi, i, j, V).powi(2)
                })
                .sum();
            kinds.push(if in_plane > vertical {
                "in-plane"
            } else {
                line_kind(&values, mode, modes)
            });
        }
        let length = self.length();
        let total_mass = p.density * p.thickness * self.width * length
            + self
                .rails
                .iter()
                .map(|r| r.density * r.area * length)
                .sum::<f64>()
            + self.masses.iter().map(|m| m.2).sum::<f64>();
        Ok(ModalModel {
            omega: pairs.values.iter().map(|l| l.sqrt()).collect(),
            supports: self.span_ends(),
            length,
            rails: self.wheel_lines.clone(),
            total_mass,
            kinds,
            shapes: ModeShapes::Hermite(HermiteShapes::new(
                modes,
                vec![mesh.xs.clone(); lines.len()],
                values,
                slopes,
            )),
            bending: None,
        })
    }
}

fn add_rail(
    r: &RailSection,
    mesh: &Mesh,
    j: usize,
    free: &[Option<usize>],
    factor: &super::StiffnessFactor,
    kk: &mut Vec<(usize, usize, f64)>,
    mm: &mut Vec<(usize, usize, f64)>,
) {
    // DOFs: u (2, linear), w (4, Hermite: w, w,x), v (4, Hermite: v, θz),
    // θx (4, Hermite: w,y, w,xy).
    const N: usize = 14;
    let polar = r.density * (r.inertia + r.lateral_inertia);
    for i in 0..mesh.xs.len() - 1 {
        let h = mesh.xs[i + 1] - mesh.xs[i];
        let (a, b) = (mesh.node(i, j) * NODE_DOFS, mesh.node(i + 1, j) * NODE_DOFS);
        let dofs = [
            a + U,
            b + U,
            a + W,
            a + WX,
            b + W,
            b + WX,
            a + V,
            a + RZ,
            b + V,
            b + RZ,
            a + WY,
            a + WXY,
            b + WY,
            b + WXY,
        ];
        let mut ke = [0.0; N * N];
        let mut me = [0.0; N * N];
        for (g, wg) in GAUSS.0.iter().zip(GAUSS.1) {
            let wgt = wg * h;
            let (f, d, dd) = hermite(*g, h);
            let lin = [1.0 - g, *g];
            let dlin = [-1.0 / h, 1.0 / h];
            // (block start, stiffness, shape, derivative in the energy, inertia)
            let mut add =
                |start: usize, len: usize, stiff: f64, sh: &[f64], de: &[f64], inertia: f64| {
                    for p in 0..len {
                        for q in 0..len {
                            ke[(start + p) * N + start + q] += wgt * stiff * de[p] * de[q];
                            me[(start + p) * N + start + q] += wgt * inertia * sh[p] * sh[q];
                        }
                    }
                };
            add(0, 2, r.e * r.area, &lin, &dlin, r.density * r.area);
            add(2, 4, r.e * r.inertia, &f, &dd, r.density * r.area);
            add(6, 4, r.e * r.lateral_inertia, &f, &dd, r.density * r.area);
            add(10, 4, r.g * r.torsion_constant, &f, &d, polar);
        }
        let f = factor.at(0.5 * (mesh.xs[i] + mesh.xs[i + 1]));
        ke.iter_mut().for_each(|k| *k *= f);
        scatter(kk, free, &dofs, &ke);
        scatter(mm, free, &dofs, &me);
    }
}

/// value · N Nᵀ at (x, y) over the bending DOFs of the element holding the point.
fn add_point(
    mesh: &Mesh,
    free: &[Option<usize>],
    x: f64,
    y: f64,
    value: f64,
    entries: &mut Vec<(usize, usize, f64)>,
) {
    let (i, j, s, t) = mesh.locate(x, y);
    let (hx, hy) = (mesh.xs[i + 1] - mesh.xs[i], mesh.ys[j + 1] - mesh.ys[j]);
    let b = bfs(s, t, hx, hy);
    let mut dofs = [0usize; 16];
    for (c, &(ix, iy)) in CORNERS.iter().enumerate() {
        let base = mesh.node(i + ix, j + iy) * NODE_DOFS;
        for (k, comp) in [W, WX, WY, WXY].into_iter().enumerate() {
            dofs[4 * c + k] = base + comp;
        }
    }
    let mut e = [0.0; 256];
    for p in 0..16 {
        for q in 0..16 {
            e[p * 16 + q] = value * b.n[p] * b.n[q];
        }
    }
    scatter(entries, free, &dofs, &e);
}
