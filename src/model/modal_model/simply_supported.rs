//! Structure model 1: the analytic simply supported uniform beam.
//!
//! φ_i(x) = sqrt(2/(mL)) sin(iπx/L),  ω_i = (iπ/L)² sqrt(EI/m).

use super::{ModalModel, ModeShapes, SineShapes};

/// Parameters of a simply supported Euler–Bernoulli beam.
#[derive(Debug, Clone, Copy)]
pub struct SimplySupportedBeam {
    /// Span length L (m).
    pub length: f64,
    /// Bending stiffness EI (N·m²).
    pub ei: f64,
    /// Mass per unit length m (kg/m).
    pub mass_per_length: f64,
}

impl SimplySupportedBeam {
    /// The first `modes` modes of the beam.
    pub fn modal_model(&self, modes: usize) -> ModalModel {
        let l = self.length;
        let root = (self.ei / self.mass_per_length).sqrt();
        let omega = (1..=modes)
            .map(|i| (i as f64 * std::f64::consts::PI / l).powi(2) * root)
            .collect();
        let mut model = ModalModel {
            omega,
            supports: vec![0.0, l],
            length: l,
            rails: vec![0.0],
            total_mass: self.mass_per_length * l,
            kinds: vec!["bending"; modes],
            shapes: ModeShapes::Sine(SineShapes {
                length: l,
                amplitude: (2.0 / (self.mass_per_length * l)).sqrt(),
                modes,
                residual_rows: Vec::new(),
            }),
            bending: Some(super::Bending {
                ei: vec![self.ei],
                unit_moment: vec![0.25 * l],
            }),
        };
        model.refresh_moment_residuals();
        model
    }
}
